"""The issue's accuracy floors on synthetic rigs: exact, near-optimal under noise, robust, distortion-proof."""

from __future__ import annotations

import numpy as np
import pytest
from rigs import make_rig
from scipy.optimize import least_squares

from mitori.synthetic import ring_rig
from triangulate import triangulate, triangulate_points, triangulate_robust
from triangulate.config import TriangulateConfig

#: The plain weighted DLT (the [triangulate] defaults are robust, with a Gauss-Newton step).
DLT = TriangulateConfig(robust=False, gauss_newton_iters=0)
GN2 = TriangulateConfig(robust=False, gauss_newton_iters=2)


def _points(rng, n):
    return rng.uniform([-0.8, -0.8, 0.2], [0.8, 0.8, 1.8], (n, 3))


def _optimal(rig, xy, start):
    """Reference: per point, scipy's least squares on the true pixel reprojection error (with distortion)."""
    out = np.empty_like(start)
    for i, x0 in enumerate(start):
        def residual(X):
            return (rig.project(X) - xy[:, i]).ravel()
        out[i] = least_squares(residual, x0, xtol=1e-12, ftol=1e-12).x
    return out


@pytest.mark.parametrize("fisheye", [False, True])
def test_noise_free_is_exact_with_every_mode(fisheye, rng):
    rig = make_rig(5, seed=3, fisheye=fisheye)
    pts = _points(rng, 200)
    xy = rig.project(pts)
    for kwargs in ({}, {"gauss_newton_iters": 3}, {"robust": True}):
        conf = TriangulateConfig(**{"robust": False, "gauss_newton_iters": 0, **kwargs})
        np.testing.assert_allclose(triangulate(rig, xy, conf=conf), pts, atol=1e-9)  # measured ~1e-13 m


def test_one_pixel_noise_is_within_5_percent_of_optimal(rng):
    rig = make_rig(4, seed=4)
    pts = _points(rng, 300)
    xy = rig.project(pts) + rng.normal(0, 1.0, (4, 300, 2))
    dlt = triangulate(rig, xy, conf=DLT)
    gn = triangulate(rig, xy, conf=GN2)
    best = _optimal(rig, xy, dlt)
    e_best = np.linalg.norm(best - pts, axis=-1).mean()
    # The floor (within 5 % of optimal) holds for Gauss-Newton: measured +0.001 %. The algebraic DLT alone
    # weights cameras by depth; measured +0.5 % to +4 % over seeds, so it is only bounded loosely here.
    assert np.linalg.norm(gn - pts, axis=-1).mean() <= 1.001 * e_best
    assert np.linalg.norm(dlt - pts, axis=-1).mean() <= 1.10 * e_best
    np.testing.assert_allclose(gn, best, atol=2e-5)  # measured max 3.4e-6 m: the lens is linearised at the pixel


def test_gross_outliers_robust_error_within_1_5x_clean(rng):
    rig = ring_rig(6, seed=5)
    pts = _points(rng, 3000)
    clean = rig.project(pts) + rng.normal(0, 1.0, (6, 3000, 2))
    dirty = clean.copy()
    out = rng.random((6, 3000)) < 0.05
    angle = rng.uniform(0, 2 * np.pi, out.sum())
    dirty[out] += rng.uniform(30, 200, out.sum())[:, None] * np.stack([np.cos(angle), np.sin(angle)], -1)
    e_clean = np.linalg.norm(triangulate(rig, clean, conf=GN2) - pts, axis=-1).mean()
    result = triangulate_robust(rig, dirty)
    e_robust = np.nanmean(np.linalg.norm(result.xyz - pts, axis=-1))
    e_plain = np.linalg.norm(triangulate(rig, dirty, conf=DLT) - pts, axis=-1).mean()
    # measured: clean 2.6 mm, robust 2.7 mm (1.03x), plain DLT on the dirty data 30 mm
    assert e_robust <= 1.5 * e_clean
    assert e_plain > 3 * e_clean
    # the largest consistent set is kept: 4 or more of 6 cameras for nearly every point
    assert np.mean(result.cameras_used >= 4) > 0.95
    assert np.isfinite(result.xyz).all()
    # an outlier observation is (almost) never used
    assert (result.used & out).sum() <= 0.01 * out.sum()


def test_robust_prefers_more_cameras_over_lower_error(rng):
    # all 4 cameras agree within the gate: keep all 4, although a pair fits with a lower error
    rig = make_rig(4, seed=6)
    pts = _points(rng, 500)
    xy = rig.project(pts) + rng.normal(0, 2.0, (4, 500, 2))
    result = triangulate_robust(rig, xy, conf=TriangulateConfig(gate="fixed", max_reproj_error_px=15.0))
    assert (result.cameras_used == 4).all()


def test_lens_distortion_does_not_degrade(rng):
    pts = _points(rng, 2000)
    noise = rng.normal(0, 1.0, (4, 2000, 2))
    errors = {}
    for k1 in (0.0, -0.2):
        rig = ring_rig(4, seed=7, k1=k1, jitter=False)
        xy = rig.project(pts) + noise
        errors[k1] = np.linalg.norm(triangulate(rig, xy, conf=GN2) - pts, axis=-1).mean()
    # measured: 3.22 mm (k1 = 0) vs 3.25 mm (k1 = -0.2), +1 %
    assert errors[-0.2] <= 1.05 * errors[0.0]


def test_two_camera_point_with_a_disagreement_is_nan(rng):
    rig = make_rig(2, seed=8)
    pts = _points(rng, 5)
    xy = rig.project(pts)
    xy[1, 0] += 80.0
    result = triangulate_robust(rig, xy)
    assert np.isnan(result.xyz[0]).all() and np.isfinite(result.xyz[1:]).all()
    assert not result.used[:, 0].any()


def test_nan_never_wins_and_weights_shapes(rng):
    rig = make_rig(4, seed=9)
    pts = _points(rng, 20)
    xy = rig.project(pts)
    xy[:3, 0] = np.nan                 # one camera left: NaN
    xy[1, 1] = np.nan                  # three left: exact
    score = np.ones(xy.shape[:-1])
    score[2, 2] = np.nan               # a NaN score counts as unseen
    result = triangulate_robust(rig, xy, score)
    assert np.isnan(result.xyz[0]).all()
    np.testing.assert_allclose(result.xyz[1:], pts[1:], atol=1e-9)
    assert result.cameras_used[1] == 3 and result.cameras_used[2] == 3
    assert result.covariance.shape == (20, 3, 3) and np.isnan(result.covariance[0]).all()


def test_covariance_predicts_the_error(rng):
    rig = make_rig(4, seed=10)
    pts = _points(rng, 4000)
    xy = rig.project(pts) + rng.normal(0, 1.0, (4, 4000, 2))
    result = triangulate_points(rig, xy, min_cameras=2, gauss_newton_iters=2)
    predicted = np.sqrt(np.trace(result.covariance, axis1=1, axis2=2))
    actual = np.linalg.norm(result.xyz - pts, axis=-1)
    # RMS error vs RMS predicted 1-sigma: measured ratio 1.00
    assert 0.9 < np.sqrt(np.mean(actual ** 2)) / np.sqrt(np.mean(predicted ** 2)) < 1.1


def test_deterministic_and_inputs_untouched(rng):
    rig = make_rig(4, seed=11)
    xy = rig.project(_points(rng, 100)) + rng.normal(0, 1.0, (4, 100, 2))
    copy = xy.copy()
    a = triangulate_robust(rig, xy).xyz
    b = triangulate_robust(rig, xy).xyz
    assert np.array_equal(a, b) and np.array_equal(xy, copy)

"""triangulate_robust / triangulate_points in chunks on the planar kernels (triangulate.planar_quality): the same
Triangulation as the points-first reference (tests/support/points_first.py) to float round-off.

The comparisons take the pixel metric at the undistorted point (``exact_metric``), as the reference does;
triangulate.planar builds it from the undistortion's last Newton Jacobian instead (~1e-7 of itself, tested in
test_planar.py), which the last test bounds. Tolerances: points 1e-9 m, errors 1e-6 px, covariances 1e-9
relative to the point's largest entry, ``used`` identical; measured at most 1e-14 m, 4e-12 px and 1e-13 here.
"""

from __future__ import annotations

import numpy as np
import points_first as ref
import pytest
from rigs import make_rig

import triangulate.chunks as chunks
import triangulate.planar as planar
import triangulate.planar_quality as planar_quality
from capture.cameras.group import CameraGroup
from triangulate import kernels, triangulate_points, triangulate_robust
from triangulate.config import TriangulateConfig
from triangulate.planar_quality import measure_gate


def _scene(rig, seed, frames=20, joints=17):
    """1 px noise, 8 % gross outliers, NaN pixels, zero / negative / NaN scores, points seen by 2 cameras
    or by one."""
    rng = np.random.default_rng(seed)
    c = len(rig)
    pts = rng.uniform([-1, -1, 0], [1, 1, 2], (frames, joints, 3))
    xy = rig.project(pts) + rng.normal(0, 1.0, (c, frames, joints, 2))
    bad = rng.random(xy.shape[:-1]) < 0.08
    xy[bad] += rng.uniform(-80, 80, (bad.sum(), 2))
    score = rng.uniform(0.3, 1.0, xy.shape[:-1])
    xy[0, ::3, 2] = np.nan
    score[1, 1::4, 5] = 0.0
    score[c - 1, 2::5, 7] = -1.0
    score[0, ::7, 9] = np.nan
    xy[2:, ::2, 11] = np.nan                        # two cameras
    xy[1:, 1::2, 13] = np.nan                       # one camera
    return xy, score


def _same(got, want):
    np.testing.assert_array_equal(np.isnan(got.xyz), np.isnan(want.xyz))
    np.testing.assert_array_equal(got.used, want.used)
    np.testing.assert_array_equal(np.isnan(got.error_px), np.isnan(want.error_px))
    np.testing.assert_allclose(got.xyz, want.xyz, atol=1e-9)
    np.testing.assert_allclose(got.error_px, want.error_px, atol=1e-6)
    scale = np.abs(want.covariance).max(axis=(-1, -2), keepdims=True)
    np.testing.assert_allclose(got.covariance / scale, want.covariance / scale, atol=1e-9)


def _skewed(rig: CameraGroup) -> CameraGroup:
    K = rig.K.copy()
    K[:, 0, 1] = 3.0
    return CameraGroup(rig.names, K, rig.dist, rig.cam_from_world, rig.image_wh, rig.fisheye)


@pytest.fixture(scope="module")
def rigs():
    return {"pinhole": make_rig(4, seed=21), "fisheye": make_rig(4, seed=22, fisheye=True),
            "skew": _skewed(make_rig(3, seed=23))}


@pytest.fixture
def small_chunks(monkeypatch):
    """Chunks of 64 points: a scene of 340 spans six, and its doubtful points fill more than one block."""
    monkeypatch.setattr(planar_quality, "_CHUNK", 64)


@pytest.fixture
def exact_metric(monkeypatch):
    """The pixel metric from the lens Jacobian at the undistorted point (the reference's), not the last Newton
    step's: on the numpy kernels (the C kernel's metric is the last step's; see the test after these)."""
    metric = planar._metric
    monkeypatch.setattr(planar, "_metric", lambda cameras, x, y, jac=None: metric(cameras, x, y))
    with kernels.numpy_only():
        yield


@pytest.mark.parametrize("kind", ["pinhole", "fisheye", "skew"])
@pytest.mark.parametrize("conf", [TriangulateConfig(), TriangulateConfig(gate="fixed", max_reproj_error_px=6.0),
                                  TriangulateConfig(gauss_newton_iters=0, min_cameras=3)],
                         ids=["noise gate", "fixed gate", "no step, 3 cameras"])
def test_robust_as_the_points_first_path(rigs, kind, conf, small_chunks, exact_metric):
    rig = rigs[kind]
    xy, score = _scene(rig, seed=len(kind))
    got = triangulate_robust(rig, xy, score, conf)
    _same(got, ref.triangulate_robust(rig, xy, score, conf))
    assert not got.used.all() and (~got.used[:, 1::2, 13]).all()     # gated; seen once: never used


@pytest.mark.parametrize("few", [0, 10_000], ids=["planar settle", "points-first settle"])
def test_a_gate_passed_in_and_either_settle(rigs, monkeypatch, small_chunks, exact_metric, few):
    """A per-joint gate measured beforehand (on other frames), and a flat batch (one gate column for all)."""
    monkeypatch.setattr(chunks, "_FEW", few)
    rig = rigs["pinhole"]
    xy, score = _scene(rig, seed=5)
    gate = measure_gate(rig, xy[:, ::2], score[:, ::2], TriangulateConfig())
    assert gate.shape == (4, 17)
    np.testing.assert_allclose(gate, ref.measure_gate(rig, xy[:, ::2], score[:, ::2], TriangulateConfig()),
                               rtol=1e-9)
    _same(triangulate_robust(rig, xy, score, gate=gate), ref.triangulate_robust(rig, xy, score, gate=gate))
    flat_xy, flat_score = xy.reshape(4, -1, 2), score.reshape(4, -1)
    _same(triangulate_robust(rig, flat_xy, flat_score), ref.triangulate_robust(rig, flat_xy, flat_score))


@pytest.mark.parametrize("iters", [0, 2])
def test_plain_dlt_as_the_points_first_path(rigs, small_chunks, exact_metric, iters):
    """robust = false: all observing cameras (triangulate_points, the other path of triangulate_tracks)."""
    rig = rigs["pinhole"]
    xy, score = _scene(rig, seed=6)
    got = triangulate_points(rig, xy, score, min_cameras=2, gauss_newton_iters=iters)
    _same(got, ref.triangulate_points(rig, xy, score, min_cameras=2, gauss_newton_iters=iters))
    assert np.isnan(got.xyz[1::2, 13]).all() and np.isfinite(got.xyz[::2, 11]).all()


def test_noise_free_points_come_back_exactly(rigs):
    """Noise-free projections: the points, zero errors, every camera used (measured 1e-15 m, 1e-11 px)."""
    rig = rigs["fisheye"]
    pts = np.random.default_rng(8).uniform([-1, -1, 0], [1, 1, 2], (30, 3))
    tri = triangulate_robust(rig, rig.project(pts))
    np.testing.assert_allclose(tri.xyz, pts, atol=1e-9)
    np.testing.assert_allclose(tri.error_px, 0.0, atol=1e-6)
    assert tri.used.all() and np.isfinite(tri.covariance).all()


def test_with_the_last_newton_metric_within_that_metric_s_error(rigs):
    """The default metric (the undistortion's last Newton Jacobian, ~1e-7 of itself) moves the results by
    that much. Measured on seeds 1-3 and 9: points 5e-11 m (robust; 2.5e-9 m for triangulate_points, whose
    Gauss-Newton step is pulled by 80 px outliers), errors 5e-6 px on errors up to ~420 px (5e-8 of them),
    covariances 3e-8; ``used`` identical."""
    rig = rigs["pinhole"]
    xy, score = _scene(rig, seed=9)
    want = ref.triangulate_robust(rig, xy, score)
    with kernels.numpy_only():
        _within_the_metric(triangulate_robust(rig, xy, score), want)
    _within_the_metric(triangulate_robust(rig, xy, score), want)        # the C kernel's observations, where built


def _within_the_metric(got, want):
    np.testing.assert_array_equal(got.used, want.used)
    np.testing.assert_allclose(got.xyz, want.xyz, atol=1e-9)
    np.testing.assert_allclose(got.error_px, want.error_px, rtol=1e-6, atol=1e-6)
    scale = np.abs(want.covariance).max(axis=(-1, -2), keepdims=True)
    np.testing.assert_allclose(got.covariance / scale, want.covariance / scale, atol=1e-6)

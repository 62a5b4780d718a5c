"""The planar fast path of ``triangulate()`` (triangulate.planar): the same points as the points-first modules.

Each case compares against an independent solution (LAPACK least squares, the homogeneous SVD) or against
the points-first functions (tests/support/points_first.py, triangulate.dlt, triangulate.robust) that the planar
kernels re-lay out.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from points_first import measure_gate, robust_points, triangulate_points
from rigs import look_at, make_rig

import triangulate.chunks as chunks
import triangulate.points as points
from capture.cameras.group import CameraGroup
from triangulate import triangulate
from triangulate.config import TriangulateConfig
from triangulate.dlt import camera_terms, dlt_points, solve_normal
from triangulate.observations import prepare, whitening
from triangulate.robust import _best_pair_inliers, _errors

DLT = TriangulateConfig(robust=False, gauss_newton_iters=0)


def _rows(rig, xy, score):
    """Per point: the weighted DLT rows ``w (x P3 - P1), w (y P3 - P2)`` of its observing cameras."""
    u = rig.undistort(xy)
    P = rig.cam_from_world
    for n in range(xy.shape[1]):
        rows = [w * (x * P[c, 2] - P[c, k]) for c in range(len(rig)) for k, x in enumerate(u[c, n])
                if (w := score[c, n]) > 0 and np.isfinite(u[c, n]).all()]
        yield n, np.array(rows)


@pytest.mark.parametrize("n_cameras, seed", [(2, 1), (4, 2), (7, 3)])
def test_dlt_agrees_with_the_svd_and_with_lapack(n_cameras, seed):
    """Noise-free: the homogeneous SVD gives the same points; noisy: LAPACK's least squares with the
    homogeneous coordinate 1 (the problem the closed-form 3x3 solve answers). Measured: 3e-13 m, 2e-14 m."""
    rig = make_rig(n_cameras, seed=seed)
    rng = np.random.default_rng(seed)
    pts = rng.uniform([-1, -1, 0], [1, 1, 2], (60, 3))
    score = rng.uniform(0.2, 1.0, (n_cameras, 60))
    clean = rig.project(pts)
    X = triangulate(rig, clean, score, DLT)
    for n, A in _rows(rig, clean, score):
        v = np.linalg.svd(A)[2][-1]
        np.testing.assert_allclose(X[n], v[:3] / v[3], atol=1e-9)
    noisy = clean + rng.normal(0, 2.0, clean.shape)
    X = triangulate(rig, noisy, score, DLT)
    for n, A in _rows(rig, noisy, score):
        np.testing.assert_allclose(X[n], np.linalg.lstsq(A[:, :3], -A[:, 3], rcond=None)[0], atol=1e-9)


def test_singular_normal_equations_give_nan():
    """Two cameras on one optical axis: a point on that axis is seen along one ray by both, its normal
    equations are singular and it stays NaN (as in triangulate.dlt); a point off the axis is exact."""
    poses = np.array([look_at(np.array([-4.0, 0.0, 1.0]), (0.0, 0.0, 1.0)),
                      look_at(np.array([-8.0, 0.0, 1.0]), (0.0, 0.0, 1.0))])
    K = np.tile([[1200.0, 0, 960], [0, 1200, 540], [0, 0, 1]], (2, 1, 1))
    rig = CameraGroup(("a", "b"), K, np.zeros((2, 5)), poses, np.tile([1920.0, 1080], (2, 1)))
    pts = np.array([[0.0, 0.0, 1.0], [0.3, 0.4, 1.2]])
    for conf in (DLT, TriangulateConfig(robust=False), TriangulateConfig()):
        X = triangulate(rig, rig.project(pts), None, conf)
        assert np.isnan(X[0]).all()
        np.testing.assert_allclose(X[1], pts[1], atol=1e-6)     # a 4 m baseline along the ray: 1e-9 m measured


def _missing(rig, rng, n):
    """Noisy observations with NaN pixels, inf pixels, zero / negative / NaN scores, and points seen once."""
    pts = rng.uniform([-1, -1, 0], [1, 1, 2], (n, 3))
    xy = rig.project(pts) + rng.normal(0, 1.0, (len(rig), n, 2))
    score = rng.uniform(0.3, 1.0, (len(rig), n))
    xy[0, ::5] = np.nan
    xy[1, 1::7, 0] = np.inf
    score[2, 2::9] = 0.0
    score[1, 3::11] = -1.0
    score[0, 4::13] = np.nan
    xy[1:, 6::17] = np.nan                       # seen by camera 0 alone
    return xy, score


@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")    # the reference path, at inf pixels
@pytest.mark.parametrize("conf", [DLT, TriangulateConfig(robust=False, gauss_newton_iters=2)],
                         ids=["dlt", "dlt+gn"])
def test_missing_observations_as_the_points_first_path(conf, rng):
    rig = make_rig(4, seed=5)
    xy, score = _missing(rig, rng, 400)
    X = triangulate(rig, xy, score, conf)
    if conf.gauss_newton_iters:
        ref = triangulate_points(rig, xy, score, min_cameras=2, gauss_newton_iters=2).xyz
    else:
        ref = dlt_points(rig, prepare(rig, xy, score), 2)
    np.testing.assert_array_equal(np.isnan(X), np.isnan(ref))
    assert np.isnan(X[6::17]).all() and np.isfinite(X).all(-1).mean() > 0.9
    np.testing.assert_allclose(X, ref, atol=1e-12)              # measured 4e-16 m


@pytest.fixture(scope="module")
def outliers():
    """4 cameras, 25 frames x 17 joints, 1 px noise, 10 % gross outliers, some missing."""
    rig = make_rig(4, seed=11)
    rng = np.random.default_rng(11)
    pts = rng.uniform([-1, -1, 0], [1, 1, 2], (25, 17, 3))
    xy = rig.project(pts) + rng.normal(0, 1.0, (4, 25, 17, 2))
    bad = rng.random((4, 25, 17)) < 0.1
    xy[bad] += rng.uniform(-80, 80, (bad.sum(), 2))
    xy[3, :, :2] = np.nan
    return rig, pts, xy


def test_default_path_as_robust_points(outliers):
    rig, pts, xy = outliers
    X = triangulate(rig, xy)
    np.testing.assert_allclose(X, robust_points(rig, xy, None, TriangulateConfig()), atol=1e-12)  # 2e-16 m
    assert np.nanmedian(np.linalg.norm(X - pts, axis=-1)) < 3e-3  # the gate drops the outliers: 1.1 mm


@pytest.mark.parametrize("few", [0, 2048], ids=["planar settle", "points-first settle"])
def test_chunks_and_sampled_gate_as_robust_points(outliers, monkeypatch, few):
    """Many chunks (doubtful points settled together at the end, in blocks) and a gate measured on a row
    sample."""
    rig, _, xy = outliers
    monkeypatch.setattr(chunks, "_FEW", few)
    monkeypatch.setattr(chunks, "_settle_block", _count(chunks._settle_block, calls := []))
    monkeypatch.setattr(points, "_WHOLE", 100)
    monkeypatch.setattr(points, "_CHUNK", 60)
    monkeypatch.setattr(points, "_SAMPLE", 200)
    monkeypatch.setattr(points, "_SETTLE", 50)                   # settled every few chunks
    X = triangulate(rig, xy)
    gate = measure_gate(rig, xy[:, ::3], None, TriangulateConfig())   # ceil(425 / 200) = every 3rd row
    np.testing.assert_allclose(X, robust_points(rig, xy, None, TriangulateConfig(), gate), atol=1e-12)
    assert (len(calls) > 0) == (few == 0)


def _count(fn, calls):
    def counted(*args, **kwargs):
        calls.append(1)
        return fn(*args, **kwargs)
    return counted


@pytest.mark.parametrize("kind", ["fisheye", "skew", "no distortion"])
def test_other_lenses_as_the_points_first_path(kind, rng):
    rig = make_rig(3, seed=4, fisheye=kind == "fisheye")
    if kind != "fisheye":
        K, dist = rig.K.copy(), rig.dist.copy()
        K[:, 0, 1] = 3.0 if kind == "skew" else 0.0
        dist[:] = dist if kind == "skew" else 0.0
        rig = CameraGroup(rig.names, K, dist, rig.cam_from_world, rig.image_wh)
    pts = rng.uniform([-1, -1, 0], [1, 1, 2], (300, 3))
    xy = rig.project(pts) + rng.normal(0, 1.0, (3, 300, 2))
    np.testing.assert_allclose(triangulate(rig, xy), robust_points(rig, xy, None, TriangulateConfig()),
                               atol=1e-11)                      # measured 1e-15 m


def test_scratch_pool_reuse_across_sizes(outliers):
    """Calls of different sizes share the kept buffers; no call sees another's numbers."""
    rig, _, xy = outliers
    first = triangulate(rig, xy)
    triangulate(rig, xy[:, :3, :5])
    np.testing.assert_array_equal(triangulate(rig, xy), first)


def _sequential_pairs(cameras, obs, M, terms, gate):
    """The camera-pair search one pair at a time (the rule the vectorised search must reproduce)."""
    n, c = obs.w.shape
    best_count, best_cost, best = np.zeros(n, int), np.full(n, np.inf), np.zeros((n, c), bool)
    for i, j in itertools.combinations(range(c), 2):
        both = obs.seen[:, i] & obs.seen[:, j]
        err = _errors(cameras, solve_normal(terms[:, i] + terms[:, j]), obs, M)
        inlier = (err <= gate) & both[:, None]
        count, cost = inlier.sum(1), np.where(inlier, err * err, 0.0).sum(1)
        better = (count > best_count) | ((count == best_count) & (cost < best_cost) & (count > 0))
        best_count, best_cost = np.where(better, count, best_count), np.where(better, cost, best_cost)
        best[better] = inlier[better]
    return best


def test_vectorised_pair_search_picks_the_sequential_choice(outliers):
    rig, _, xy = outliers
    obs = prepare(rig, xy)
    M, terms = whitening(rig, obs.u), camera_terms(rig, obs)
    gate = np.full(obs.w.shape, 4.0)
    got = _best_pair_inliers(rig, obs, M, terms, gate)
    np.testing.assert_array_equal(got, _sequential_pairs(rig, obs, M, terms, gate))
    assert got.any() and not got.all()


def test_metric_from_the_last_newton_step_is_the_metric_at_the_point(rng):
    """The pixel metric built from the undistortion's last Newton Jacobian (a point within 1e-7 of the
    result) is the metric at the undistorted point (triangulate.observations.whitening) to ~1e-7 of itself;
    unusable observations get the metric at the origin, as the zeroed coordinates do."""
    from triangulate.planar import prepare_planar, scratch_pool

    rig = make_rig(4, seed=3)
    pts = rng.uniform([-1, -1, 0], [1, 1, 2], (2000, 3))
    xy = rig.project(pts) + rng.normal(0, 1.0, (4, 2000, 2))
    xy[1, :50] = np.nan
    score = rng.uniform(0.2, 1.0, (4, 2000))
    score[2, 50:80] = 0.0
    with scratch_pool():
        obs = prepare_planar(rig, np.ascontiguousarray(xy), score)
        got = np.transpose(obs.M, (2, 1, 0)).copy()                       # (n, C, 3)
        u = np.stack([obs.x.T, obs.y.T], axis=-1)
    want = whitening(rig, u)
    scale = np.maximum(want[..., 0], want[..., 2])[..., None]             # the metric's size, px^2
    assert (np.abs(got - want) / scale).max() < 1e-6                       # measured 5e-15 to 9e-8 (seeds 0-2)
    assert (obs.x[1, :50] == 0).all() and (obs.w[2, 50:80] == 0).all()

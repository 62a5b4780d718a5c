"""The C kernel of the default triangulation (triangulate/_kernels.c) against the numpy kernels it replaces.

The numpy kernels are themselves checked against independent solutions and the points-first modules
(test_planar.py, which now runs through the C kernel where it is built); here the two are compared on the same
inputs, including every kind of bad observation, and the C kernel's own contract is checked: strided inputs,
block edges, determinism, and wrong buffers refused without a crash.

Tolerances: the two compute the same formulas in a different order (a matmul's sums against a loop's, a division
against a multiplication by the inverse), and each takes the pixel metric from the lens Jacobian at the start of
the undistortion's last Newton step, within 1e-7 (normalised) of the result: numpy's chunk and C's 256-point
blocks end that iteration at their own step counts. The metric then differs by up to ~1e-7 of itself. Measured:
most points agree to 2e-16 to 2e-15 m; a point whose Gauss-Newton steps are pulled by an 80 px outlier (no robust
gate) moves by up to 3e-9 m. The bound, 1e-8 m, is far below anything physical.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rigs import make_rig

from capture.cameras.group import CameraGroup
from triangulate import kernels, triangulate, triangulate_robust
from triangulate.chunks import linear_points
from triangulate.config import TriangulateConfig
from triangulate.planar import prepare_planar, scratch_pool

TOL = 1e-8  # m: see the module docstring
needs_c = pytest.mark.skipif(kernels.compiled is None, reason="the C kernel was not built")

CONFIGS = {
    "default": TriangulateConfig(),
    "plain DLT": TriangulateConfig(robust=False, gauss_newton_iters=0),
    "DLT + 3 Gauss-Newton": TriangulateConfig(robust=False, gauss_newton_iters=3),
    "fixed gate, 3 cameras": TriangulateConfig(gate="fixed", min_cameras=3),
    "robust, no Gauss-Newton": TriangulateConfig(gauss_newton_iters=0),
}


def _scene(seed: int, n_cameras: int = 4, frames: int = 90, joints: int = 17, rig: CameraGroup | None = None):
    """Points 0.3-2 m around the rigs' target, 1 px noise, 4 % gross outliers, and every kind of bad
    observation: NaN and inf pixels, zero, negative and NaN scores, points seen by one camera, a point behind
    a camera."""
    rng = np.random.default_rng(seed)
    rig = make_rig(n_cameras, seed=seed) if rig is None else rig
    pts = rng.uniform([-0.8, -0.8, 0.1], [0.8, 0.8, 2.0], (frames, joints, 3))
    xy = rig.project(pts) + rng.normal(0, 1.0, (n_cameras, frames, joints, 2))
    score = rng.uniform(0.2, 1.0, (n_cameras, frames, joints))
    outlier = rng.random((n_cameras, frames, joints)) < 0.04
    xy[outlier] += rng.normal(0, 80, (outlier.sum(), 2))
    xy[0, 1, :3] = np.nan
    xy[1, 2, 4, 0] = np.inf
    score[2, 3, :2] = 0.0
    score[3, 3, 2:4] = -1.0
    score[1, 4, 5] = np.nan
    xy[1:, 5, 6] = np.nan                                         # seen by one camera only
    R, t = rig.cam_from_world[0, :, :3], rig.cam_from_world[0, :, 3]
    xy[:, 6, 7] = rig.project((R.T @ -t - 0.5 * R[2])[None])[:, 0]     # 0.5 m behind camera 0
    return rig, xy, score


def _both(rig, xy, score, conf):
    X = triangulate(rig, xy, score, conf)
    with kernels.numpy_only():
        X_np = triangulate(rig, xy, score, conf)
    return X, X_np


@needs_c
@pytest.mark.parametrize("name", list(CONFIGS))
@pytest.mark.parametrize("seed", [1, 2])
def test_the_c_kernel_gives_the_numpy_kernels_points(name, seed):
    """Every configuration, on scenes with outliers and bad observations: the same points within 1e-8 m, NaN at
    the same points."""
    rig, xy, score = _scene(seed)
    X, X_np = _both(rig, xy, score, CONFIGS[name])
    np.testing.assert_array_equal(np.isnan(X), np.isnan(X_np))
    assert np.isnan(X[5, 6]).all()                                  # seen by one camera
    np.testing.assert_allclose(X, X_np, rtol=0, atol=TOL)


@needs_c
@pytest.mark.parametrize("kind", ["skew", "no distortion", "tangential only", "7 cameras"])
def test_lens_and_rig_variants(kind):
    """A skewed K, lenses without distortion or with tangential terms alone, and a 7-camera ring: the same points."""
    rig = make_rig(7 if kind == "7 cameras" else 4, seed=5)
    K, dist = rig.K.copy(), rig.dist.copy()
    if kind == "skew":
        K[:, 0, 1] = 3.0
    elif kind == "no distortion":
        dist[:] = 0.0
    elif kind == "tangential only":
        dist[:, [0, 1, 4]] = 0.0
    rig = CameraGroup(rig.names, K, dist, rig.cam_from_world, rig.image_wh)
    rig, xy, score = _scene(6, len(rig), rig=rig)
    X, X_np = _both(rig, xy, score, TriangulateConfig())
    np.testing.assert_array_equal(np.isnan(X), np.isnan(X_np))
    np.testing.assert_allclose(X, X_np, rtol=0, atol=TOL)


@needs_c
@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n_cameras=st.integers(2, 6), n=st.integers(1, 600),
       missing=st.floats(0.0, 0.6), gn=st.integers(0, 2), robust=st.booleans())
def test_any_scene_gives_the_numpy_kernels_points(seed, n_cameras, n, missing, gn, robust):
    """Random rigs, point counts, shares of missing observations (NaN pixels or zero scores), outliers and
    settings: the two kernels agree point for point, NaN included."""
    rng = np.random.default_rng(seed)
    rig = make_rig(n_cameras, seed=seed % 1000, k1=rng.uniform(-0.3, 0.1))
    pts = rng.uniform([-0.8, -0.8, 0.1], [0.8, 0.8, 2.0], (n, 3))
    xy = rig.project(pts) + rng.normal(0, 1.0, (n_cameras, n, 2))
    score = rng.uniform(0.1, 1.0, (n_cameras, n))
    gone = rng.random((n_cameras, n)) < missing
    xy[gone & (rng.random((n_cameras, n)) < 0.5)] = np.nan
    score[gone & ~np.isnan(xy[..., 0])] = 0.0
    far = rng.random((n_cameras, n)) < 0.05
    xy[far] += rng.normal(0, 60, (far.sum(), 2))
    X, X_np = _both(rig, xy, score, TriangulateConfig(robust=robust, gauss_newton_iters=gn))
    np.testing.assert_array_equal(np.isnan(X), np.isnan(X_np))
    np.testing.assert_allclose(X, X_np, rtol=0, atol=TOL)


@needs_c
def test_noise_free_points_are_exact():
    """Known answer: noise-free projections through full lens distortion give the true points back (1e-9 m)."""
    rig = make_rig(4, seed=3)
    rng = np.random.default_rng(3)
    pts = rng.uniform([-0.8, -0.8, 0.1], [0.8, 0.8, 2.0], (500, 3))
    np.testing.assert_allclose(triangulate(rig, rig.project(pts)), pts, rtol=0, atol=1e-9)


@needs_c
def test_the_observations_match_the_numpy_kernels():
    """kernels.linear against prepare_planar + linear_points, array by array; the metric within 1e-6 of itself:
    numpy takes the lens Jacobian from its chunk-wide last Newton step, C from its block's."""
    rig, xy, score = _scene(7)
    flat_xy, flat_score = xy.reshape(4, -1, 2), score.reshape(4, -1)
    with scratch_pool():
        obs, X, err = (np.copy(a) if isinstance(a, np.ndarray) else a for a in
                       kernels.linear(rig, flat_xy, flat_score, 2))
        obs = type(obs)(*(np.copy(getattr(obs, k)) for k in ("x", "y", "w", "M", "seen")))
        ref = prepare_planar(rig, flat_xy, flat_score)
        X_ref, _, err_ref = linear_points(rig, ref, 2)
        np.testing.assert_array_equal(obs.seen, ref.seen)
        np.testing.assert_array_equal(obs.w, ref.w)
        np.testing.assert_allclose(obs.x, ref.x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(obs.y, ref.y, rtol=0, atol=1e-12)
        scale = np.abs(ref.M).max(axis=(0, 2))[None, :, None]               # per camera: ~f^2
        assert (np.abs(obs.M - ref.M) <= 1e-6 * scale).all()
        np.testing.assert_array_equal(np.isnan(X), np.isnan(X_ref))
        np.testing.assert_allclose(X, X_ref, rtol=0, atol=TOL)
        np.testing.assert_array_equal(np.isnan(err), np.isnan(err_ref))
        np.testing.assert_allclose(err, err_ref, rtol=1e-6, atol=TOL)


@needs_c
@pytest.mark.parametrize("n", [1, 255, 256, 257, 1000])
def test_block_edges(n):
    """Point counts around the kernel's 256-point block: the same points as the numpy kernels."""
    rig, xy, score = _scene(8, frames=60)
    xy, score = xy.reshape(4, -1, 2)[:, :n], score.reshape(4, -1)[:, :n]
    X, X_np = _both(rig, xy, score, TriangulateConfig())
    np.testing.assert_array_equal(np.isnan(X), np.isnan(X_np))
    np.testing.assert_allclose(X, X_np, rtol=0, atol=TOL)


@needs_c
def test_strided_inputs_and_determinism():
    """A slice of a longer clip (strided pixels and scores) gives the points of its contiguous copy, bit for bit;
    so does a second call."""
    rig, xy, score = _scene(9, frames=200)
    part_xy, part_score = xy[:, 50:150], score[:, 50:150]
    assert not part_xy.flags.c_contiguous
    X = triangulate(rig, part_xy, part_score)
    np.testing.assert_array_equal(X, triangulate(rig, np.ascontiguousarray(part_xy), np.ascontiguousarray(part_score)))
    np.testing.assert_array_equal(X, triangulate(rig, part_xy, part_score))


@needs_c
def test_fisheye_lenses_use_the_numpy_kernels():
    rig = make_rig(4, seed=4, fisheye=True)
    assert kernels.which(rig) == "numpy"
    rng = np.random.default_rng(4)
    pts = rng.uniform([-0.8, -0.8, 0.1], [0.8, 0.8, 2.0], (50, 3))
    np.testing.assert_allclose(triangulate(rig, rig.project(pts)), pts, rtol=0, atol=1e-6)


@needs_c
def test_wrong_buffers_are_refused():
    """The raw kernel checks every buffer's size and type: a ValueError, not a crash or a write out of bounds."""
    rig = make_rig(2, seed=1)
    pack = kernels._pack(rig)
    n = 10
    xy = np.zeros((2, n, 2))
    x, y, w, err, M, X = (np.empty(s) for s in ((2, n), (2, n), (2, n), (2, n), (3, 2, n), (3, n)))
    seen = np.empty((2, n), bool)
    kernels.compiled.linear(2, n, pack, xy, None, x, y, w, M, seen, X, err, 2)    # the right buffers work
    with pytest.raises(ValueError, match="x:"):
        kernels.compiled.linear(2, n, pack, xy, None, np.empty((2, 5)), y, w, M, seen, X, err, 2)
    with pytest.raises(ValueError, match="xy"):
        kernels.compiled.linear(2, n, pack, xy.astype(np.float32), None, x, y, w, M, seen, X, err, 2)
    with pytest.raises(ValueError, match="score"):
        kernels.compiled.linear(2, n, pack, xy, np.ones((2, n + 1)), x, y, w, M, seen, X, err, 2)
    with pytest.raises(ValueError, match="rig"):
        kernels.compiled.linear(3, n, pack, np.zeros((3, n, 2)), None, x, y, w, M, seen, X, err, 2)
    with pytest.raises(ValueError, match="used"):
        kernels.compiled.refine(2, n, pack, x, y, w, M, np.ones((2, n)), X, 1, 2)       # float, not bool
    with pytest.raises(ValueError, match="contiguous"):
        kernels.compiled.refine(2, n, pack, x, y, w, M, seen, X.T, 1, 2)
    with pytest.raises(ValueError, match="rig"):
        kernels.compiled.linear(2, n, pack.astype(np.int64), xy, None, x, y, w, M, seen, X, err, 2)
    with pytest.raises(ValueError, match="seen"):
        kernels.compiled.linear(2, n, pack, xy, None, x, y, w, M, seen.astype(np.int8), X, err, 2)
    with pytest.raises(ValueError, match="share memory"):
        kernels.compiled.linear(2, n, pack, xy, None, x, x, w, M, seen, X, err, 2)     # x is y too
    with pytest.raises(ValueError, match="share memory"):
        kernels.compiled.refine(2, n, pack, x, y, w, M, seen, M.reshape(-1)[:3 * n].reshape(3, n), 1, 2)  # X in M
    with pytest.raises(ValueError, match="C x n"):
        kernels.compiled.linear(2**40, 2**40, pack, xy, None, x, y, w, M, seen, X, err, 2)


def test_no_points():
    """No frames, no points, or frames without joints: empty results of the batch's shape (both paths)."""
    rig = make_rig(3, seed=1)
    for batch in ((0, 17), (0,), (5, 0)):
        xy = np.zeros((3,) + batch + (2,))
        assert triangulate(rig, xy).shape == batch + (3,)
        assert triangulate_robust(rig, xy).xyz.shape == batch + (3,)


def test_an_installed_mitori_has_the_c_kernel():
    """Where a C compiler is installed (CI), installing mitori builds the kernel; a build failure would otherwise
    only show as slower benchmarks."""
    if shutil.which("cc") is None and shutil.which("gcc") is None:
        pytest.skip("no C compiler here")
    assert kernels.compiled is not None


def test_without_the_c_kernel_the_numpy_kernels_run_and_say_so(monkeypatch, caplog):
    """An install that could not compile the kernel: triangulate() still gives the points (numpy kernels), and
    -v logging says why it is slower."""
    monkeypatch.setattr(kernels, "compiled", None)
    kernels._say.cache_clear()
    rig = make_rig(3, seed=2)
    pts = np.random.default_rng(2).uniform([-0.8, -0.8, 0.1], [0.8, 0.8, 2.0], (40, 3))
    with caplog.at_level("INFO", logger="triangulate.kernels"):
        np.testing.assert_allclose(triangulate(rig, rig.project(pts)), pts, rtol=0, atol=1e-9)
    assert kernels.which(rig) == "numpy"
    assert "the C kernel was not built" in caplog.text
    kernels._say.cache_clear()

"""Linear DLT triangulation: exact on noise-free data, NaN with too few views, camera order irrelevant."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rigs import make_rig

from base.errors import InputError, ShapeError
from capture.keypoints.tracks2d import Tracks2D
from triangulate import reprojection_error, triangulate, triangulate_tracks
from triangulate.config import TriangulateConfig

#: The plain weighted DLT (the [triangulate] defaults are robust, with a Gauss-Newton step).
DLT = TriangulateConfig(robust=False, gauss_newton_iters=0)


@settings(max_examples=40, deadline=None)
@given(n_cameras=st.integers(2, 8), seed=st.integers(0, 10_000), fisheye=st.booleans())
def test_noise_free_points_come_back(n_cameras, seed, fisheye):
    rig = make_rig(n_cameras, seed=seed, fisheye=fisheye)
    pts = np.random.default_rng(seed).uniform([-1, -1, 0], [1, 1, 2], (50, 3))
    xyz = triangulate(rig, rig.project(pts), conf=DLT)
    np.testing.assert_allclose(xyz, pts, atol=1e-6)  # the bound; measured ~1e-12 m


def test_batch_shape_and_missing_views(rng):
    rig = make_rig(3, seed=7)
    pts = rng.uniform([-1, -1, 0], [1, 1, 2], (4, 5, 3))
    xy = rig.project(pts)
    xy[0, 0, 0] = np.nan          # seen by 2 cameras: still exact
    xy[:2, 1, 1] = np.nan         # seen by 1 camera: NaN
    xyz = triangulate(rig, xy, conf=DLT)
    assert xyz.shape == (4, 5, 3)
    np.testing.assert_allclose(xyz[0, 0], pts[0, 0], atol=1e-9)
    assert np.isnan(xyz[1, 1]).all()
    assert np.isfinite(xyz).all(-1).sum() == 19


def test_zero_score_means_unused(rng):
    rig = make_rig(3, seed=8)
    pts = rng.uniform([-1, -1, 0], [1, 1, 2], (10, 3))
    xy = rig.project(pts)
    xy[2] += 500.0                # a wildly wrong camera, given zero weight
    score = np.ones(xy.shape[:-1])
    score[2] = 0.0
    np.testing.assert_allclose(triangulate(rig, xy, score, conf=DLT), pts, atol=1e-9)


def test_permuting_cameras_changes_nothing(rng):
    rig = make_rig(5, seed=9)
    pts = rng.uniform([-1, -1, 0], [1, 1, 2], (30, 3))
    xy = rig.project(pts) + rng.normal(0, 1.0, (5, 30, 2))
    order = rng.permutation(5)
    np.testing.assert_allclose(triangulate(rig.subset(order), xy[order], conf=DLT), triangulate(rig, xy, conf=DLT),
                               atol=1e-10)


def test_noise_gives_millimetre_error(rng):
    # 1 px noise, f ~ 1400 px, 4 m away: ~3 mm per view; 4 views -> a few mm. Measured mean ~2 mm.
    rig = make_rig(4, seed=10)
    pts = rng.uniform([-0.8, -0.8, 0.2], [0.8, 0.8, 1.8], (2000, 3))
    xy = rig.project(pts) + rng.normal(0, 1.0, (4, 2000, 2))
    err = np.linalg.norm(triangulate(rig, xy, conf=DLT) - pts, axis=-1)
    assert err.mean() < 0.005
    assert np.nanmean(reprojection_error(rig, triangulate(rig, xy, conf=DLT), xy)) < 1.5


def test_shape_errors(rig4):
    with pytest.raises(ShapeError, match=r"xy: expected shape \(4, \.\.\., 2\)"):
        triangulate(rig4, np.zeros((3, 10, 2)), conf=DLT)
    with pytest.raises(ShapeError, match="score"):
        triangulate(rig4, np.zeros((4, 10, 2)), np.ones((4, 9)), conf=DLT)


def test_tracks_match_cameras_by_name(rng):
    rig = make_rig(4, seed=11)
    pts = rng.uniform([-1, -1, 0], [1, 1, 2], (6, 2, 3))
    order = [2, 0, 3, 1]
    xy = rig.project(pts)[order]
    tracks = Tracks2D(xy, np.ones(xy.shape[:-1]), ("a", "b"), tuple(rig.names[i] for i in order), 60.0)
    motion, quality = triangulate_tracks(rig, tracks, name="m")
    np.testing.assert_allclose(motion.xyz, pts, atol=1e-9)
    assert quality["reconstructed_fraction"] == 1.0 and quality["cameras_used"].shape == (6, 2)
    bad = Tracks2D(xy, np.ones(xy.shape[:-1]), ("a", "b"), ("x",) + tracks.camera_names[1:], 60.0)
    with pytest.raises(InputError, match=r"cameras \['x'\]"):
        triangulate_tracks(rig, bad)

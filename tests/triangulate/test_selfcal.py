"""Refining a rig from the subject: known answers on a seeded synthetic rig, the gauge, degenerate input."""

from __future__ import annotations

import numpy as np
import pytest

from base.errors import InputError, ShapeError
from capture.cameras.group import CameraGroup
from mitori.synthetic import body_proportions, observe, ring_rig, squat
from triangulate.motion import Motion3D
from triangulate.selfcal import SelfCalConfig, keep_gauge, knocked_rig, refine_rig, rig_difference, to_input_world


@pytest.fixture(scope="module")
def scene():
    rig = ring_rig(4, seed=3)
    full = squat(body_proportions(1.75), seed=3)                    # 180 frames at 60 fps
    motion = Motion3D(full.xyz, full.joint_names, 60.0, "squat")    # 3 s, 180 frames, 17 joints
    tracks = observe(rig, motion, noise_px=1.0, seed=3)
    return rig, motion, tracks, knocked_rig(rig, (1, 3), 3.0, 0.05, seed=0)


@pytest.fixture(scope="module")
def refined(scene):
    _, _, tracks, knocked = scene
    return {solver: refine_rig(knocked, tracks.xy, tracks.score, SelfCalConfig(solver=solver))
            for solver in ("schur", "pycolmap")}


@pytest.mark.parametrize("solver", ["schur", "pycolmap"])
def test_refine_recovers_knocked_cameras(scene, refined, solver):
    rig, _, tracks, knocked = scene
    rot0, moved0, _ = rig_difference(rig, knocked)
    assert rot0.max() > 1.5 and moved0.max() > 30                    # the knock is visible after alignment
    result = refined[solver]
    assert result.ok, result.message
    rot, moved, scale = rig_difference(rig, result.cameras)
    # 1 px noise; measured 0.028 deg / 1.76 mm (schur), 0.030 deg / 1.79 mm (pycolmap); over seeds 0-5 of this
    # scene the worst camera is 0.03-0.06 deg and 1.3-3.1 mm (with 60 of the 180 frames: 0.03-0.11 deg, 2-6.5 mm)
    assert rot.max() < 0.1
    assert moved.max() < 3.0
    assert abs(scale - 1) < 0.005             # measured: 0.16 %
    assert np.all(result.after_px < 1.1)      # 1 px noise per coordinate: median error ~0.93 px
    assert np.all(result.before_px > 10)
    assert result.rotation_change_deg[[1, 3]].min() > 1.5


def test_gauge_keeps_the_input_world(scene, refined):
    knocked, result = scene[3], refined["schur"]
    # the mean centre and the spread of the centres (metric scale) of the input are kept
    assert np.allclose(result.cameras.centers.mean(0), knocked.centers.mean(0), atol=1e-6)
    spread = [np.linalg.norm(g.centers - g.centers.mean(0), axis=1).sum() for g in (knocked, result.cameras)]
    assert spread[1] == pytest.approx(spread[0], rel=0.01)


def test_keep_gauge_undoes_a_similarity(scene):
    rig = scene[0]
    rng = np.random.default_rng(1)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    R = q * np.sign(np.linalg.det(q))
    s, t = 2.5, np.array([0.3, -1.0, 4.0])
    # world' = s R world + t: cam_from_world' = [R_c R^T | s t_c - R_c R^T t]
    moved = np.concatenate([rig.R @ R.T, (s * rig.t - np.einsum("cij,j->ci", rig.R @ R.T, t))[..., None]], -1)
    gauge = keep_gauge(rig.cam_from_world, moved)
    assert gauge[0] == pytest.approx(s) and np.allclose(gauge[1], R) and np.allclose(gauge[2], t)
    back, _ = to_input_world(moved, np.zeros((0, 3)), gauge)
    assert np.allclose(back, rig.cam_from_world, atol=1e-9)


def test_refine_focal(scene):
    rig, _, tracks, _ = scene
    K = rig.K.copy()
    K[2, :2, :2] *= 1.02
    off = CameraGroup(rig.names, K, rig.dist, rig.cam_from_world, rig.image_wh)
    every3 = (slice(None), slice(None, None, 3))                   # 60 frames are enough here
    result = refine_rig(off, tracks.xy[every3], tracks.score[every3], SelfCalConfig(refine_focal=True))
    # focal length and depth are nearly confounded at 4.5 m from a 1.8 m subject: the 2 % error shrinks to 1.1 %
    # (measured) and the camera moves along its axis to make up the rest; the reprojection error reaches the noise
    assert abs(result.focal_change[2] * 1.02 - 1) < 0.015
    assert np.all(result.after_px < 1.0)                             # measured: 0.91-0.94 px


def test_too_few_frames_refused(scene):
    rig, _, tracks, _ = scene
    with pytest.raises(InputError, match="too few frames"):
        refine_rig(rig, tracks.xy[:, :5], tracks.score[:, :5])


def test_a_still_subject_refused(scene):
    rig, _, tracks, _ = scene
    xy = np.repeat(tracks.xy[:, :1], 30, axis=1)
    with pytest.raises(InputError, match="too little motion"):
        refine_rig(rig, xy, np.repeat(tracks.score[:, :1], 30, axis=1))


def test_a_camera_that_saw_nothing_refused(scene):
    rig, _, tracks, _ = scene
    score = tracks.score.copy()
    score[2] = 0.1                                                  # below min_score 0.3
    with pytest.raises(InputError, match="cam_2"):
        refine_rig(rig, tracks.xy, score)


def test_wrong_shape_refused(scene):
    rig, _, tracks, _ = scene
    with pytest.raises(ShapeError, match="xy"):
        refine_rig(rig, tracks.xy[:3], tracks.score[:3])
    with pytest.raises(ShapeError, match="score"):
        refine_rig(rig, tracks.xy, tracks.score[:, :, :3])

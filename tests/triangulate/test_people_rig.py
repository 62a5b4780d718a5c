"""A rig from people alone: known answers on a seeded synthetic rig and squat, and refused input."""

from __future__ import annotations

import numpy as np
import pytest

from base.errors import InputError, ShapeError
from mitori.synthetic import body_proportions, observe, ring_rig, squat
from triangulate.config import PLAIN_DLT
from triangulate.motion import Motion3D
from triangulate.people_rig import ANKLE_HEIGHT, build_people_rig, estimate_stature
from triangulate.points import triangulate
from triangulate.selfcal import keep_gauge, rig_difference


@pytest.fixture(scope="module")
def scene():
    rig = ring_rig(4, seed=3)
    body = body_proportions(1.75)
    full = squat(body, seed=3)
    motion = Motion3D(full.xyz[::3], full.joint_names, 20.0, "squat")   # 60 frames, 17 joints
    tracks = observe(rig, motion, noise_px=1.0, seed=3)
    return rig, body, motion, tracks


@pytest.fixture(scope="module")
def people(scene):
    rig, body, _, tracks = scene
    return build_people_rig(rig, tracks.xy, tracks.score, tracks.joint_names, body.stature)


def test_stature_from_segments(scene):
    _, body, motion, _ = scene
    assert estimate_stature(motion.xyz, motion.joint_names) == pytest.approx(body.stature, rel=1e-9)


def test_people_rig_recovers_the_rig(scene, people):
    rig = scene[0]
    rot, moved, scale = rig_difference(rig, people.cameras)
    assert rot.max() < 0.3                    # measured: 0.030 deg, 1 px noise
    assert abs(scale - 1) < 0.01              # measured: 0.04 %
    assert moved.max() < 10                   # measured: 2.0 mm
    assert len(people.edges) == 3 and min(n for _, _, n in people.edges) > 900   # of 1020 shared joints


def test_people_rig_world_frame(scene, people):
    rig, body, _, tracks = scene
    _, R, _ = keep_gauge(rig.cam_from_world, people.cameras.cam_from_world)
    # the true up (world z) as the people rig sees it; off by the performer's lean in the upright frames
    assert np.degrees(np.arccos(R[2, 2])) < 5.0                          # measured: 3.1 deg
    xyz = triangulate(people.cameras, tracks.xy, tracks.score, PLAIN_DLT)
    ankles = xyz[:, [tracks.joint_names.index(j) for j in ("left_ankle", "right_ankle")], 2]
    assert np.percentile(ankles, 10) == pytest.approx(ANKLE_HEIGHT * body.stature, abs=0.03)  # floor at z = 0


def test_a_camera_sharing_nothing_is_refused(scene):
    rig, body, _, tracks = scene
    score = tracks.score.copy()
    score[1] = 0.0
    with pytest.raises(InputError, match=r"cameras \['cam_1'\]"):
        build_people_rig(rig, tracks.xy, score, tracks.joint_names, body.stature)


def test_bad_height_and_shapes_refused(scene):
    rig, _, _, tracks = scene
    with pytest.raises(InputError, match="height"):
        build_people_rig(rig, tracks.xy, tracks.score, tracks.joint_names, -1.0)
    with pytest.raises(ShapeError):
        build_people_rig(rig, tracks.xy[:, :, :5], tracks.score, tracks.joint_names, 1.75)

"""Seeded synthetic scenes with known ground truth, shared by tests, benchmarks and the demo.

World frame everywhere: z up, floor z = 0, metres, radians inside. The batter stands near the origin with the
pitcher along +x (see :mod:`mitori.synthetic.swing`); cameras are OpenCV (x right, y down, z forward) with
``cam_from_world`` poses. Every random draw comes from ``np.random.default_rng(seed)``: the same seed gives
bit-identical scenes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from capture.cameras.group import CameraGroup
from capture.keypoints.tracks2d import Tracks2D
from mitori.synthetic.body import (
    LIMBS,
    ROTATION_JOINTS,
    SEGMENT_RATIOS,
    BodyPose,
    BodyProportions,
    body_proportions,
    forward_kinematics,
    rotation_zyx,
    standing_pose,
)
from mitori.synthetic.camera_rigs import broadcast_camera, look_at, ring_rig
from mitori.synthetic.observe import click, inside_image, observe
from mitori.synthetic.posing import REFERENCE_BODY, perform
from mitori.synthetic.squat_motion import SQUAT_PHASES, squat, squat_pose
from mitori.synthetic.swing import SWING_PHASES, batting_swing, swing_phases, swing_pose
from triangulate.motion import Motion3D

__all__ = [
    "LIMBS", "REFERENCE_BODY", "ROTATION_JOINTS", "SEGMENT_RATIOS", "SQUAT_PHASES", "SWING_PHASES",
    "BodyPose", "BodyProportions", "DemoScene", "batting_swing", "body_proportions", "broadcast_camera",
    "click", "demo_scene", "fastest_frame", "forward_kinematics", "inside_image", "look_at", "observe",
    "perform", "ring_rig", "rotation_zyx", "squat", "squat_pose", "standing_pose", "swing_phases",
    "swing_pose",
]

#: Segments a query performer's factors are drawn for, each uniform in ``QUERY_SCALE_RANGE``.
QUERY_SEGMENTS: tuple[str, ...] = ("upper_arm", "forearm", "thigh", "shank", "trunk", "shoulder_width", "hip_width")
QUERY_SCALE_RANGE: tuple[float, float] = (0.85, 1.15)


@dataclass(frozen=True, eq=False)
class DemoScene:
    """A complete synthetic capture and broadcast query.

    Attributes:
        body: the teaching performer (1.75 m, standard proportions).
        motion: the teaching swing, ``(F, 17, 3)`` metres.
        rig: the 6-camera capture ring.
        tracks: ``(6, F, 17, 2)`` rig observations (1 px noise, 2 % dropout, 1 % outliers).
        broadcast: the one-camera centre-field view.
        query_body: a differently proportioned performer (segments x0.85-1.15).
        query_motion: the same swing by ``query_body``, with its own small variation.
        query_frame: a frame of ``query_motion`` in the rotation phase, where the pose changes fastest.
        second_motion: a squat by ``body``, for multi-motion libraries.
    """

    body: BodyProportions
    motion: Motion3D
    rig: CameraGroup
    tracks: Tracks2D
    broadcast: CameraGroup
    query_body: BodyProportions
    query_motion: Motion3D
    query_frame: int
    second_motion: Motion3D


def fastest_frame(motion: Motion3D, frames: tuple[int, int]) -> int:
    """The frame in ``[start, end)`` where the joints move fastest (mean joint speed, central differences)."""
    speed = np.linalg.norm(np.gradient(motion.xyz, axis=0), axis=-1).mean(axis=1)
    start, end = frames
    return int(start + np.argmax(speed[start:end]))


def demo_scene(seed: int = 0) -> DemoScene:
    """The demo's scene: a teaching swing filmed by a ring, and a query swing for the broadcast camera.

    Args:
        seed: seeds the teaching performance, the rig jitter, the observations, the query performer's
            proportions and the query's variation (``seed + 1``).

    Returns:
        The :class:`DemoScene`.
    """
    rng = np.random.default_rng(seed)
    body = body_proportions(1.75)
    motion = batting_swing(body, seed=seed, name="swing")
    rig = ring_rig(6, seed=seed)
    tracks = observe(rig, motion, noise_px=1.0, dropout=0.02, outlier_rate=0.01, seed=seed)
    factors = dict(zip(QUERY_SEGMENTS, rng.uniform(*QUERY_SCALE_RANGE, len(QUERY_SEGMENTS))))
    query_body = body_proportions(1.75, factors)
    query_motion = batting_swing(query_body, seed=seed + 1, name="swing_query")
    query_frame = fastest_frame(query_motion, swing_phases(seed=seed + 1)["rotation"])
    return DemoScene(body, motion, rig, tracks, broadcast_camera(), query_body, query_motion, query_frame,
                     squat(body, seed=seed, name="squat"))

"""A bodyweight squat with the arms raised forward: a second motion, clearly unlike the batting swing.

World frame for ``yaw_deg = 0``: z up, floor z = 0, metres; the performer stands at the origin facing +x,
feet 0.40 m apart, sinks the pelvis from 0.905 m to 0.52 m while the arms swing up to horizontal in front,
holds, and stands back up.
"""

from __future__ import annotations

import numpy as np

from base.joints import COCO17
from mitori.synthetic.body import BodyPose, BodyProportions
from mitori.synthetic.posing import REFERENCE_BODY, frame_fractions, jitter, perform, smooth_keys, solve_pose
from triangulate.motion import Motion3D

#: Phases of the squat, ``[start, end)`` as fractions of the duration.
SQUAT_PHASES: dict[str, tuple[float, float]] = {
    "stand": (0.0, 0.12), "descend": (0.12, 0.45), "hold": (0.45, 0.60), "ascend": (0.60, 0.92), "rest": (0.92, 1.0),
}

_KEY_U = np.array([0.0, 0.12, 0.45, 0.60, 0.92, 1.0])
_A = REFERENCE_BODY.ankle_height
_UP, _DOWN = 0, 1  # rows of _POSES

# Standing and bottom poses for the reference body: metres and degrees (yaw, pitch, roll).
_POSES: dict[str, tuple[tuple[float, ...], tuple[float, ...]]] = {
    "pelvis_xyz": ((0, 0, .905), (-.12, 0, .52)),
    "pelvis_ypr": ((0, 5, 0), (0, 40, 0)),
    "trunk_ypr": ((0, 3, 0), (0, 8, 0)),
    "head_yp": ((0, 0), (0, 10)),
    "left_ankle": ((0, .20, _A), (0, .20, _A)),
    "right_ankle": ((0, -.20, _A), (0, -.20, _A)),
    "left_wrist": ((.05, .22, .86), (.75, .17, .90)),
    "right_wrist": ((.05, -.22, .86), (.75, -.17, .90)),
    "left_knee_pole": ((1, .35, 0), (1, .35, 0)),
    "right_knee_pole": ((1, -.35, 0), (1, -.35, 0)),
    "left_elbow_pole": ((-1, 0, 0), (0, .3, -1)),
    "right_elbow_pole": ((-1, 0, 0), (0, -.3, -1)),
}
_KEY_POSE = (_UP, _UP, _DOWN, _DOWN, _UP, _UP)  # which pose each key time holds
_ANGLE_CHANNELS = ("pelvis_ypr", "trunk_ypr", "head_yp")
_TIMING_STD, _DEPTH_STD_M, _LEAN_STD_DEG = 0.002, 0.02, 2.0  # timing: within ±12 ms for 3 s


def squat_pose(fps: float = 60.0, duration_s: float = 3.0, seed: int = 0) -> BodyPose:
    """The squat's joint-angle curves, solved on the reference body (see :func:`squat`)."""
    rng = np.random.default_rng(seed)
    key_u = _KEY_U.copy()
    key_u[1:-1] += jitter(rng, _TIMING_STD, len(key_u) - 2)
    keys = {name: np.array([poses[p] for p in _KEY_POSE], dtype=float) for name, poses in _POSES.items()}
    bottom = np.array(_KEY_POSE) == _DOWN
    keys["pelvis_xyz"][bottom, 2] += jitter(rng, _DEPTH_STD_M, ())
    keys["pelvis_ypr"][bottom, 1] += jitter(rng, _LEAN_STD_DEG, ())
    for name in _ANGLE_CHANNELS:
        keys[name] = np.deg2rad(keys[name])
    u = frame_fractions(fps, duration_s)
    return solve_pose({name: smooth_keys(key_u, values, u) for name, values in keys.items()})


def squat(body: BodyProportions, fps: float = 60.0, duration_s: float = 3.0, seed: int = 0,
          name: str = "squat", yaw_deg: float = 0.0) -> Motion3D:
    """One squat performed by ``body``; same conventions as :func:`~mitori.synthetic.swing.batting_swing`.

    Args:
        body: the performer's segment lengths.
        fps: frames per second.
        duration_s: seconds; ``round(duration_s * fps)`` frames, phases as in :data:`SQUAT_PHASES`.
        seed: per-performance variation of depth (±4 cm), lean (±4°) and timing.
        name: the motion's name.
        yaw_deg: turn of the whole performance about the world z axis, degrees (0: facing +x).

    Returns:
        :class:`~triangulate.motion.Motion3D` with ``(F, 17, 3)`` COCO-17 joints, metres.
    """
    xyz = perform(body, squat_pose(fps, duration_s, seed), ("left_ankle", "right_ankle"), yaw_deg)
    return Motion3D(xyz, COCO17, fps, name)

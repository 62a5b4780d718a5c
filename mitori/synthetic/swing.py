"""A right-handed baseball batting swing, authored as joint-angle curves.

World frame for ``batter_yaw_deg = 0``: z up, floor z = 0, metres; the pitcher is far along +x; the batter
stands near the origin side-on, left (front) shoulder toward the pitcher, facing -y (home plate is in front of
the batter, at y < 0). The back (right) foot stays planted at about (-0.28, 0) m; the front (left) foot lifts
during the load and strides about 0.17 m toward the pitcher. Hips and shoulders then turn counter-clockwise
seen from above (toward the pitcher), and the hands travel from behind the back shoulder through the hitting
zone in front of the plate to a high finish over the front shoulder.
"""

from __future__ import annotations

import numpy as np

from base.joints import COCO17
from mitori.synthetic.body import BodyPose, BodyProportions
from mitori.synthetic.posing import (
    REFERENCE_BODY,
    frame_fractions,
    jitter,
    perform,
    phase_frames,
    smooth_keys,
    smoothstep,
    solve_pose,
)
from triangulate.motion import Motion3D

#: Phases of the swing, ``[start, end)`` as fractions of the duration.
SWING_PHASES: dict[str, tuple[float, float]] = {
    "stance": (0.0, 0.20),          # set up, slight sway
    "load": (0.20, 0.40),           # weight back, hands back and up, front knee lifts
    "stride": (0.40, 0.58),         # front foot forward and down
    "rotation": (0.58, 0.70),       # hips then shoulders turn, hands through the hitting zone; ends at contact
    "follow_through": (0.70, 1.0),  # arms extend, then wrap around to the finish
}

# Key times: start, end of stance, top of load, front foot down, contact, extension, finish, end (hold).
_KEY_U = np.array([0.0, 0.20, 0.40, 0.58, 0.70, 0.80, 0.92, 1.0])
_PHASE_KEYS = {"stance": (0, 1), "load": (1, 2), "stride": (2, 3), "rotation": (3, 4), "follow_through": (4, 7)}
_A = REFERENCE_BODY.ankle_height
_GRIP_WIDTH_M = 0.09  # wrist to wrist, both hands on the handle

# Key values for the reference body, one row per key time. Metres and degrees (yaw, pitch, roll).
_KEYS: dict[str, list[tuple[float, ...]]] = {
    "pelvis_xyz": [(0, 0, .86), (0, 0, .86), (-.05, 0, .87), (.04, 0, .83), (.08, .01, .80), (.10, 0, .795),
                   (.09, 0, .785), (.09, 0, .785)],
    "pelvis_ypr": [(-90, 15, 0), (-90, 15, 0), (-100, 17, -3), (-95, 15, 0), (-25, 12, 3), (-8, 10, 2),
                   (-2, 8, 0), (-2, 8, 0)],
    "trunk_ypr": [(0, 10, 0), (0, 10, 0), (-12, 10, -3), (-18, 10, 0), (-20, 12, 12), (-5, 8, 8), (0, 5, 4),
                  (0, 5, 4)],
    "head_yp": [(-15, 12), (-15, 12), (-18, 12), (-15, 12), (-15, 20), (-12, 15), (-5, 8), (-5, 8)],
    "left_ankle": [(.28, 0, _A), (.28, 0, _A), (.24, .02, _A + .14), (.45, -.03, _A), (.45, -.03, _A),
                   (.45, -.03, _A), (.45, -.03, _A), (.45, -.03, _A)],
    "right_ankle": [(-.28, 0, _A)] * 8,
    "grip": [(-.10, -.47, 1.40), (-.10, -.47, 1.40), (-.22, -.42, 1.47), (-.20, -.42, 1.42), (.37, -.50, .99),
             (.56, -.25, 1.10), (.40, .15, 1.45), (.40, .15, 1.45)],
    "grip_axis": [(0, 0, -1), (0, 0, -1), (.2, .2, -1), (.2, 0, -1), (.3, 1, 0), (1, .5, 0), (0, 0, -1),
                  (0, 0, -1)],  # right wrist -> left wrist (the bottom hand is nearer the knob)
    "left_knee_pole": [(.3, -1, 0), (.3, -1, 0), (-.5, -1, 0), (.3, -1, 0), (.6, -1, 0), (1, -.6, 0),
                       (1, -.5, 0), (1, -.5, 0)],
    "right_knee_pole": [(-.3, -1, 0), (-.3, -1, 0), (-.4, -1, 0), (-.3, -1, 0), (.5, -1, 0), (1, -.8, 0),
                        (1, -.6, 0), (1, -.6, 0)],
    "left_elbow_pole": [(.3, 0, -1), (.3, 0, -1), (.3, 0, -1), (.3, 0, -1), (0, 0, -1), (0, -.3, -1),
                        (-.3, 0, -1), (-.3, 0, -1)],
    "right_elbow_pole": [(-1, .3, -.3), (-1, .3, -.3), (-1, .3, 0), (-1, .3, -.3), (0, .3, -1), (.3, 0, -1),
                         (1, 0, -.3), (1, 0, -.3)],
}
_ANGLE_CHANNELS = ("pelvis_ypr", "trunk_ypr", "head_yp")

# Per-performance variation of the key values: std in the keys' units, clipped at 2 std.
_VARIATION: dict[str, tuple[float, ...]] = {
    "pelvis_xyz": (.01, .01, .005), "pelvis_ypr": (2.0, 1.0, 1.0), "trunk_ypr": (2.0, 1.0, 1.0),
    "head_yp": (2.0, 2.0), "grip": (.015, .015, .015),
}
_TIMING_STD = 0.0015  # of the duration, on interior key times: within ±7.5 ms for 2.5 s, so two performances
#                       differ by under a frame at 60 fps and frame k of one corresponds to frame k of another
_STRIDE_STD_M, _LIFT_STD_M = 0.02, 0.02
_SWAY_M, _SWAY_PERIOD_S = 0.01, 1.2


def _key_times(rng: np.random.Generator) -> np.ndarray:
    key_u = _KEY_U.copy()
    key_u[1:-1] += jitter(rng, _TIMING_STD, len(key_u) - 2)
    return key_u


def _key_values(rng: np.random.Generator) -> dict[str, np.ndarray]:
    keys = {name: np.array(rows, dtype=float) for name, rows in _KEYS.items()}
    for name, std in _VARIATION.items():
        keys[name] += jitter(rng, std, keys[name].shape)
    keys["left_ankle"][3:, 0] += jitter(rng, _STRIDE_STD_M, ())
    keys["left_ankle"][2, 2] += jitter(rng, _LIFT_STD_M, ())
    for name in _ANGLE_CHANNELS:
        keys[name] = np.deg2rad(keys[name])
    return keys


def _targets(fps: float, duration_s: float, seed: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    key_u = _key_times(rng)  # drawn first, so swing_phases can replay it
    keys = _key_values(rng)
    u = frame_fractions(fps, duration_s)
    out = {name: smooth_keys(key_u, values, u) for name, values in keys.items()}
    fade = 1 - smoothstep((u - 0.08) / 0.12)  # sway only while in the stance
    phase = rng.uniform(0, 2 * np.pi)
    sway = _SWAY_M * np.sin(2 * np.pi * u * duration_s / _SWAY_PERIOD_S + phase) * fade
    out["pelvis_xyz"][:, 0] += sway
    out["grip"][:, 0] += sway
    axis = out.pop("grip_axis")
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    grip = out.pop("grip")
    out["left_wrist"] = grip + 0.5 * _GRIP_WIDTH_M * axis
    out["right_wrist"] = grip - 0.5 * _GRIP_WIDTH_M * axis
    return out


def swing_pose(fps: float = 60.0, duration_s: float = 2.5, seed: int = 0) -> BodyPose:
    """The swing's joint-angle curves (and the reference body's root path), independent of any performer.

    Args:
        fps: frames per second.
        duration_s: length of the performance, seconds; frames are ``round(duration_s * fps)``.
        seed: per-performance variation (a few degrees and centimetres, timing within a few ms).

    Returns:
        The :class:`BodyPose`, solved on :data:`~mitori.synthetic.posing.REFERENCE_BODY`.
    """
    return solve_pose(_targets(fps, duration_s, seed))


def swing_phases(fps: float = 60.0, duration_s: float = 2.5, seed: int = 0) -> dict[str, tuple[int, int]]:
    """Frame ranges ``[start, end)`` of each phase of :data:`SWING_PHASES` in the performance ``seed``."""
    key_u = _key_times(np.random.default_rng(seed))
    bounds = {name: (key_u[a], key_u[b]) for name, (a, b) in _PHASE_KEYS.items()}
    return phase_frames(bounds, fps, duration_s)


def batting_swing(body: BodyProportions, fps: float = 60.0, duration_s: float = 2.5, seed: int = 0,
                  name: str = "swing", batter_yaw_deg: float = 0.0) -> Motion3D:
    """A right-handed batting swing performed by ``body``.

    Every body plays the same joint-angle curves (:func:`swing_pose`); the root is re-placed so the back
    foot stays planted and the lower foot stands on the floor.

    Args:
        body: the performer's segment lengths.
        fps: frames per second.
        duration_s: seconds; ``round(duration_s * fps)`` frames, phases as in :data:`SWING_PHASES`.
        seed: per-performance variation; the same seed gives bit-identical output.
        name: the motion's name.
        batter_yaw_deg: turn of the whole scene about the world z axis, degrees (0: pitcher along +x).

    Returns:
        :class:`~triangulate.motion.Motion3D` with ``(F, 17, 3)`` COCO-17 joints, metres.
    """
    xyz = perform(body, swing_pose(fps, duration_s, seed), ("right_ankle",), batter_yaw_deg)
    return Motion3D(xyz, COCO17, fps, name)

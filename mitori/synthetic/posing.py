"""From keyframed targets to joint-angle curves, and from joint-angle curves to any performer's joints.

A motion is authored once, as smooth curves of pelvis and trunk angles plus targets for the ankles and
wrists, for the fixed :data:`REFERENCE_BODY`. Analytic two-link inverse kinematics on that reference body turns
the targets into joint rotations (a :class:`~mitori.synthetic.body.BodyPose`); those rotations are the motion.
Any performer then plays the same rotations through forward kinematics (:func:`perform`), so a differently
proportioned body performs the same joint-angle curves; only its root translation is adapted to its legs.
"""

from __future__ import annotations

import numpy as np

from base.joints import COCO17
from mitori.synthetic.body import (
    ROTATION_JOINTS,
    BodyPose,
    BodyProportions,
    axis_rotation,
    body_proportions,
    forward_kinematics,
    rotation_zyx,
)

#: The body every motion's inverse kinematics is solved on: 1.75 m, unscaled segments.
REFERENCE_BODY: BodyProportions = body_proportions(1.75)

_REACH = 1.0 - 1e-6  # keep a limb a hair short of straight so its bending plane stays defined
_ANKLES = (COCO17.index("left_ankle"), COCO17.index("right_ankle"))


def smooth_keys(key_u: np.ndarray, values: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Monotone cubic Hermite curve through keys (Fritsch-Carlson, as PCHIP), at rest at both ends.

    No overshoot between keys, continuous velocity, and exactly constant between equal keys.

    Args:
        key_u: ``(K,)`` strictly increasing key times (any unit, e.g. fractions of the duration).
        values: ``(K, ...)`` key values.
        u: ``(F,)`` sample times, clipped to ``[key_u[0], key_u[-1]]``.

    Returns:
        ``(F, ...)`` samples.
    """
    key_u, values = np.asarray(key_u, dtype=float), np.asarray(values, dtype=float)
    flat = values.reshape(len(key_u), -1)
    h = np.diff(key_u)[:, None]
    delta = np.diff(flat, axis=0) / h
    w1, w2 = 2 * h[1:] + h[:-1], h[1:] + 2 * h[:-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        harmonic = (w1 + w2) / (w1 / delta[:-1] + w2 / delta[1:])
    slope = np.zeros_like(flat)
    slope[1:-1] = np.where(delta[:-1] * delta[1:] > 0, harmonic, 0.0)
    u = np.clip(np.asarray(u, dtype=float), key_u[0], key_u[-1])
    k = np.clip(np.searchsorted(key_u, u, side="right") - 1, 0, len(key_u) - 2)
    hk = h[k]
    s = (u - key_u[k])[:, None] / hk
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    out = h00 * flat[k] + h10 * hk * slope[k] + h01 * flat[k + 1] + h11 * hk * slope[k + 1]
    return out.reshape((len(u),) + values.shape[1:])


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def two_link(root, target, pole, l1: float, l2: float, hinge: float):
    """Analytic inverse kinematics of a two-segment limb (hip-knee-ankle or shoulder-elbow-wrist).

    Args:
        root: ``(F, 3)`` proximal joint, metres.
        target: ``(F, 3)`` wanted distal joint, metres; pulled in to the limb's reach when too far.
        pole: ``(F, 3)`` direction the middle joint should point to (need not be unit or perpendicular).
        l1, l2: upper and lower segment lengths, metres.
        hinge: +1 when the middle joint bends about the segment's +y (knee: foot goes back), -1 about -y (elbow).

    Returns:
        ``(world_from_upper (F, 3, 3), flexion (F,))``: the upper segment's frame (its -z along the segment,
        its y the bending axis) and the bend angle at the middle joint, radians.
    """
    v = target - root
    dist = np.linalg.norm(v, axis=-1)
    e = v / dist[:, None]
    d = np.clip(dist, abs(l1 - l2) + 1e-9, _REACH * (l1 + l2))[:, None]
    b = _unit(pole - np.sum(pole * e, axis=-1, keepdims=True) * e)
    a1 = (l1**2 - l2**2 + d**2) / (2 * d)
    h = np.sqrt(np.maximum(l1**2 - a1**2, 0.0))
    upper, lower = (a1 * e + h * b) / l1, ((d - a1) * e - h * b) / l2
    y = hinge * np.cross(b, e)
    z = -upper
    frame = np.stack([np.cross(y, z), y, z], axis=-1)
    flexion = np.arctan2(np.linalg.norm(np.cross(upper, lower), axis=-1), np.sum(upper * lower, axis=-1))
    return frame, flexion


def solve_pose(targets: dict[str, np.ndarray], body: BodyProportions = REFERENCE_BODY) -> BodyPose:
    """Joint rotations that put ``body`` on the given targets.

    Args:
        targets: per-frame curves, all world frame unless said otherwise, F frames:
            ``pelvis_xyz (F, 3)`` metres; ``pelvis_ypr (F, 3)`` world yaw, pitch, roll of the pelvis, radians;
            ``trunk_ypr (F, 3)`` trunk relative to the pelvis, radians; ``head_yp (F, 2)`` world yaw and pitch of
            the head, radians; ``left_ankle``, ``right_ankle``, ``left_wrist``, ``right_wrist`` ``(F, 3)``
            metres; ``left_knee_pole``, ``right_knee_pole``, ``left_elbow_pole``, ``right_elbow_pole``
            ``(F, 3)`` directions the knees and elbows point to.
        body: the body the targets were authored for.

    Returns:
        The :class:`BodyPose`; ankles and wrists land on their targets wherever those are within reach.
    """
    root_rot = rotation_zyx(*targets["pelvis_ypr"].T)
    spine = root_rot @ rotation_zyx(*targets["trunk_ypr"].T)
    head = rotation_zyx(*targets["head_yp"].T)
    off = body.offsets()
    rot = {"trunk": np.swapaxes(root_rot, -1, -2) @ spine, "neck": np.swapaxes(spine, -1, -2) @ head}
    limbs = (("hip", "knee", "ankle", root_rot, body.thigh, body.shank, 1.0),
             ("shoulder", "elbow", "wrist", spine, body.upper_arm, body.forearm, -1.0))
    for upper, middle, end, parent, l1, l2, hinge in limbs:
        for side in ("left", "right"):
            base = targets["pelvis_xyz"] + parent @ off[f"{side}_{upper}"]
            pole = targets[f"{side}_{middle}_pole"]
            frame, flexion = two_link(base, targets[f"{side}_{end}"], pole, l1, l2, hinge)
            rot[f"{side}_{upper}"] = np.swapaxes(parent, -1, -2) @ frame
            rot[f"{side}_{middle}"] = axis_rotation(1, hinge * flexion)
    rotations = np.stack([rot[name] for name in ROTATION_JOINTS], axis=1)
    return BodyPose(targets["pelvis_xyz"], root_rot, rotations)


def perform(body: BodyProportions, pose: BodyPose, anchor: tuple[str, ...] = ("right_ankle",),
            yaw_deg: float = 0.0, reference: BodyProportions = REFERENCE_BODY) -> np.ndarray:
    """Play ``pose`` (authored on ``reference``) with ``body``: joint rotations unchanged, root re-placed.

    The root moves so that the mean of the ``anchor`` joints follows the reference's path scaled by the ratio
    of leg lengths, and so that the lower ankle stands at ``body.ankle_height`` (feet on the floor z = 0).
    For the reference body itself this reproduces the authored root exactly.

    Args:
        body: the performer.
        pose: F frames of joint rotations.
        anchor: joint names whose mean is kept on the scaled reference path (a planted foot).
        yaw_deg: turn of the whole performance about the world z axis through the origin, degrees.
        reference: the body ``pose`` was authored on.

    Returns:
        ``(F, 17, 3)`` world joint positions, COCO-17 order, metres.
    """
    idx = [COCO17.index(a) for a in anchor]
    ref_anchor = forward_kinematics(reference, pose)[:, idx].mean(axis=1)
    rel = forward_kinematics(body, pose.moved_to(np.zeros_like(pose.root_xyz)))
    root = np.empty_like(pose.root_xyz)
    root[:, :2] = ref_anchor[:, :2] * (body.leg_length / reference.leg_length) - rel[:, idx, :2].mean(axis=1)
    root[:, 2] = body.ankle_height - rel[:, _ANKLES, 2].min(axis=1)
    xyz = rel + root[:, None, :]
    return xyz @ axis_rotation(2, np.deg2rad(yaw_deg)).T


def jitter(rng: np.random.Generator, sigma, shape, bound: float = 2.0) -> np.ndarray:
    """Gaussian draws of std ``sigma`` clipped to ``±bound·sigma``, so variation stays within a known range."""
    sigma = np.asarray(sigma, dtype=float)
    return np.clip(rng.normal(size=shape), -bound, bound) * sigma


def frame_fractions(fps: float, duration_s: float) -> np.ndarray:
    """``(F,)`` each frame's time as a fraction of the duration, ``F = round(duration_s * fps)`` (at least 2)."""
    fps, duration_s = float(fps), float(duration_s)
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps: expected a positive frame rate, got {fps}")
    n = int(round(duration_s * fps)) if np.isfinite(duration_s) else 0
    if n < 2:
        raise ValueError(f"duration_s: {duration_s} s at {fps} fps gives {n} frames; at least 2 are needed")
    return np.arange(n) / (duration_s * fps)


def phase_frames(bounds: dict[str, tuple[float, float]], fps: float, duration_s: float) -> dict[str, tuple[int, int]]:
    """Frame ranges ``[start, end)`` of phases given as ``[start, end)`` fractions of the duration."""
    u = frame_fractions(fps, duration_s)
    return {name: (int(np.searchsorted(u, a - 1e-12)), int(np.searchsorted(u, b - 1e-12)))
            for name, (a, b) in bounds.items()}


def smoothstep(x) -> np.ndarray:
    """``3x^2 - 2x^3`` on ``x`` clipped to [0, 1]: 0 -> 1 with zero slope at both ends."""
    x = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
    return x * x * (3 - 2 * x)

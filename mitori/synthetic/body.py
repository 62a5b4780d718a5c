"""Synthetic performers: anthropometric segment lengths and forward kinematics to COCO-17 joints.

Body frame (the pelvis, and every segment at rest): x forward, y left, z up, metres. With every joint rotation
the identity the performer stands upright facing +x with the arms hanging by the sides.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, fields, replace

import numpy as np

from base.arrays import frozen_array
from base.joints import COCO17

#: Segment lengths as fractions of stature H (Drillis & Contini 1966, as drawn in Winter, "Biomechanics and
#: Motor Control of Human Movement", fig. 4.1). Landmark heights follow: ankle 0.039 H, knee 0.285 H,
#: hip 0.530 H, shoulder 0.818 H, elbow 0.632 H, wrist 0.486 H, eyes and ears 0.936 H, vertex 1.0 H.
SEGMENT_RATIOS: dict[str, float] = {
    "ankle_height": 0.039,    # floor -> ankle joint
    "shank": 0.246,           # knee -> ankle
    "thigh": 0.245,           # hip -> knee
    "hip_width": 0.19,        # left hip joint -> right hip joint
    "trunk": 0.288,           # hip centre -> shoulder centre
    "shoulder_width": 0.23,   # left shoulder joint -> right shoulder joint
    "upper_arm": 0.186,       # shoulder -> elbow
    "forearm": 0.146,         # elbow -> wrist
    "neck": 0.118,            # shoulder centre -> head origin (ear level)
    "head": 0.130,            # chin -> vertex; scales the face points below
}

#: The segments a plain float ``limb_scale`` multiplies.
LIMBS: tuple[str, ...] = ("upper_arm", "forearm", "thigh", "shank")

#: Face points in the head frame (x forward, y left, z up; origin at ear level), in units of the head length.
FACE_POINTS: dict[str, tuple[float, float, float]] = {
    "nose": (0.48, 0.0, -0.19),
    "left_eye": (0.38, 0.14, 0.0), "right_eye": (0.38, -0.14, 0.0),
    "left_ear": (-0.08, 0.34, 0.0), "right_ear": (-0.08, -0.34, 0.0),
}
HEAD_TOP = 0.064 / 0.130  # vertex above the head origin (ear level, 0.936 H), in head lengths

#: Joints that carry a rotation in a :class:`BodyPose`, in array order; each is ``parent_from_joint``.
ROTATION_JOINTS: tuple[str, ...] = (
    "trunk", "neck", "left_hip", "right_hip", "left_knee", "right_knee",
    "left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
)

# The kinematic tree, parents first: (node, parent frame, rotation joint applied at the node or None).
# "pelvis" is the root; "spine" sits at the hip centre and carries the trunk rotation; "neck" sits at the
# shoulder centre and carries the head orientation. Offsets come from BodyProportions.offsets().
_TREE: tuple[tuple[str, str, str | None], ...] = (
    ("left_hip", "pelvis", "left_hip"), ("left_knee", "left_hip", "left_knee"),
    ("left_ankle", "left_knee", None),
    ("right_hip", "pelvis", "right_hip"), ("right_knee", "right_hip", "right_knee"),
    ("right_ankle", "right_knee", None),
    ("spine", "pelvis", "trunk"), ("neck", "spine", "neck"),
    ("left_shoulder", "spine", "left_shoulder"), ("left_elbow", "left_shoulder", "left_elbow"),
    ("left_wrist", "left_elbow", None),
    ("right_shoulder", "spine", "right_shoulder"), ("right_elbow", "right_shoulder", "right_elbow"),
    ("right_wrist", "right_elbow", None),
) + tuple((name, "neck", None) for name in FACE_POINTS)


@dataclass(frozen=True)
class BodyProportions:
    """Segment lengths of a performer, metres (see :data:`SEGMENT_RATIOS` for each segment's definition).

    ``height_m`` is the nominal stature the ratios were applied to; :attr:`stature` is the floor-to-vertex
    height these segments actually stack up to (they differ when segments were scaled).
    """

    height_m: float
    ankle_height: float
    shank: float
    thigh: float
    hip_width: float
    trunk: float
    shoulder_width: float
    upper_arm: float
    forearm: float
    neck: float
    head: float

    def __post_init__(self):
        for f in fields(self):
            value = float(getattr(self, f.name))
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"BodyProportions.{f.name} must be a positive length in metres, got {value}")
            object.__setattr__(self, f.name, value)

    @property
    def leg_length(self) -> float:
        """Hip joint to ankle joint with the knee straight, metres."""
        return self.thigh + self.shank

    @property
    def stature(self) -> float:
        """Floor to vertex standing upright, metres."""
        return self.ankle_height + self.leg_length + self.trunk + self.neck + HEAD_TOP * self.head

    def offsets(self) -> dict[str, np.ndarray]:
        """Each tree node's ``(3,)`` offset from its parent, in the parent's frame, metres."""
        hw, sw = self.hip_width / 2, self.shoulder_width / 2
        out = {
            "left_hip": (0.0, hw, 0.0), "right_hip": (0.0, -hw, 0.0),
            "left_knee": (0.0, 0.0, -self.thigh), "right_knee": (0.0, 0.0, -self.thigh),
            "left_ankle": (0.0, 0.0, -self.shank), "right_ankle": (0.0, 0.0, -self.shank),
            "spine": (0.0, 0.0, 0.0), "neck": (0.0, 0.0, self.trunk),
            "left_shoulder": (0.0, sw, self.trunk), "right_shoulder": (0.0, -sw, self.trunk),
            "left_elbow": (0.0, 0.0, -self.upper_arm), "right_elbow": (0.0, 0.0, -self.upper_arm),
            "left_wrist": (0.0, 0.0, -self.forearm), "right_wrist": (0.0, 0.0, -self.forearm),
        }
        for name, point in FACE_POINTS.items():
            out[name] = np.array(point) * self.head + (0.0, 0.0, self.neck)
        return {k: np.asarray(v, dtype=float) for k, v in out.items()}


def body_proportions(height_m: float = 1.75, limb_scale: float | dict[str, float] = 1.0) -> BodyProportions:
    """Segment lengths from anthropometric ratios of stature.

    Args:
        height_m: stature, metres (0.5 to 2.5).
        limb_scale: a factor for the four limb segments (:data:`LIMBS`), or a dict from segment name (any key
            of :data:`SEGMENT_RATIOS`, e.g. ``{"upper_arm": 1.1, "thigh": 0.9}``) to its factor (0.5 to 2).

    Returns:
        The performer's :class:`BodyProportions`.

    Raises:
        ValueError: height or a factor out of range, or an unknown segment name (with a did-you-mean hint).
    """
    height_m = float(height_m)
    if not (np.isfinite(height_m) and 0.5 <= height_m <= 2.5):
        raise ValueError(f"height_m: expected a stature between 0.5 and 2.5 m, got {height_m}")
    factors = _scale_factors(limb_scale)
    lengths = {k: r * height_m * factors.get(k, 1.0) for k, r in SEGMENT_RATIOS.items()}
    return BodyProportions(height_m=height_m, **lengths)


def _scale_factors(limb_scale) -> dict[str, float]:
    if not isinstance(limb_scale, dict):
        limb_scale = dict.fromkeys(LIMBS, limb_scale)
    out = {}
    for key, value in limb_scale.items():
        if key not in SEGMENT_RATIOS:
            hint = difflib.get_close_matches(str(key), SEGMENT_RATIOS, n=1)
            suggestion = f"; did you mean {hint[0]!r}?" if hint else ""
            raise ValueError(f"limb_scale: unknown segment {key!r}{suggestion} Segments: {list(SEGMENT_RATIOS)}")
        value = float(value)
        if not (np.isfinite(value) and 0.5 <= value <= 2.0):
            raise ValueError(f"limb_scale[{key!r}]: expected a factor between 0.5 and 2, got {value}")
        out[key] = value
    return out


def axis_rotation(axis: int, angle) -> np.ndarray:
    """Right-handed rotation by ``angle`` (radians, shape ``S``) about coordinate axis 0, 1 or 2 -> ``S + (3, 3)``."""
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    out = np.zeros(angle.shape + (3, 3))
    out[..., axis, axis] = 1.0
    out[..., i, i], out[..., i, j], out[..., j, i], out[..., j, j] = c, -s, s, c
    return out


def rotation_zyx(yaw, pitch=0.0, roll=0.0) -> np.ndarray:
    """``Rz(yaw) @ Ry(pitch) @ Rx(roll)``, radians (broadcast shapes ``S``) -> ``S + (3, 3)``.

    In the body frame: yaw turns to the left, positive pitch bends forward, positive roll lifts the left side.
    """
    yaw, pitch, roll = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (yaw, pitch, roll)))
    return axis_rotation(2, yaw) @ axis_rotation(1, pitch) @ axis_rotation(0, roll)


@dataclass(frozen=True, eq=False)
class BodyPose:
    """Joint rotations over F frames, independent of any body's proportions.

    Attributes:
        root_xyz: ``(F, 3)`` pelvis (hip centre) position in the world, metres.
        root_rot: ``(F, 3, 3)`` pelvis orientation, ``world_from_pelvis``.
        rotations: ``(F, R, 3, 3)`` ``parent_from_joint`` rotations in :data:`ROTATION_JOINTS` order.
    """

    root_xyz: np.ndarray
    root_rot: np.ndarray
    rotations: np.ndarray

    def __post_init__(self):
        xyz = frozen_array(self.root_xyz, "BodyPose.root_xyz", (None, 3))
        f = xyz.shape[0]
        rot = frozen_array(self.root_rot, "BodyPose.root_rot", (f, 3, 3))
        joints = frozen_array(self.rotations, "BodyPose.rotations", (f, len(ROTATION_JOINTS), 3, 3))
        for name, r in (("root_rot", rot), ("rotations", joints)):
            if not np.allclose(r @ np.swapaxes(r, -1, -2), np.eye(3), atol=1e-6) or np.any(np.linalg.det(r) < 0):
                raise ValueError(f"BodyPose.{name} must hold proper rotation matrices")
        object.__setattr__(self, "root_xyz", xyz)
        object.__setattr__(self, "root_rot", rot)
        object.__setattr__(self, "rotations", joints)

    @property
    def n_frames(self) -> int:
        return self.root_xyz.shape[0]

    def rotation(self, joint: str) -> np.ndarray:
        """``(F, 3, 3)`` ``parent_from_joint`` rotation of ``joint`` (a name in :data:`ROTATION_JOINTS`)."""
        return self.rotations[:, ROTATION_JOINTS.index(joint)]

    def moved_to(self, root_xyz: np.ndarray) -> "BodyPose":
        """The same rotations with the pelvis at ``root_xyz (F, 3)``, metres."""
        return replace(self, root_xyz=root_xyz)


def standing_pose(n_frames: int = 1, root_xyz=(0.0, 0.0, 0.0)) -> BodyPose:
    """Every joint rotation the identity (upright, facing +x, arms hanging), pelvis at ``root_xyz (3,)`` metres."""
    eye = np.broadcast_to(np.eye(3), (n_frames, len(ROTATION_JOINTS), 3, 3))
    return BodyPose(np.tile(np.asarray(root_xyz, dtype=float), (n_frames, 1)), eye[:, 0], eye)


def forward_kinematics(body: BodyProportions, pose: BodyPose) -> np.ndarray:
    """COCO-17 joint positions of ``body`` in ``pose``.

    Args:
        body: segment lengths, metres.
        pose: F frames of root pose and joint rotations.

    Returns:
        ``(F, 17, 3)`` world coordinates in :data:`base.joints.COCO17` order, metres.
    """
    offsets = body.offsets()
    frames = {"pelvis": pose.root_rot}
    points = {"pelvis": pose.root_xyz}
    for node, parent, joint in _TREE:
        points[node] = points[parent] + frames[parent] @ offsets[node]
        frames[node] = frames[parent] if joint is None else frames[parent] @ pose.rotation(joint)
    return np.stack([points[name] for name in COCO17], axis=1)

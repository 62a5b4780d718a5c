"""The joint vocabulary: canonical (COCO) joint names and the extras some layouts have, free-form names mapped
onto them, bones, and the limb parts (body axes) that duplicate removal and matching compare."""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

COCO17: tuple[str, ...] = (
    "nose", "left_eye", "right_eye", "left_ear", "right_ear",
    "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
    "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle",
)

#: Joints beyond COCO-17 that some layouts provide, in the order they follow COCO-17 in outputs.
EXTRA_JOINTS: tuple[str, ...] = (
    "neck", "pelvis", "head_top", "left_big_toe", "left_small_toe", "left_heel",
    "right_big_toe", "right_small_toe", "right_heel",
)
CANONICAL_ORDER: tuple[str, ...] = COCO17 + EXTRA_JOINTS

#: The 12 limb joints a user may click in a broadcast frame.
LIMB_JOINTS: tuple[str, ...] = (
    "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
    "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle",
)


@dataclass(frozen=True)
class LimbPart:
    """A body axis (paper §3.2): the segment from ``proximal`` to ``distal`` joint."""

    name: str
    proximal: str
    distal: str


#: The paper's 4 parts: upper arms and thighs.
PARTS_4: tuple[LimbPart, ...] = (
    LimbPart("left_upper_arm", "left_shoulder", "left_elbow"),
    LimbPart("right_upper_arm", "right_shoulder", "right_elbow"),
    LimbPart("left_thigh", "left_hip", "left_knee"),
    LimbPart("right_thigh", "right_hip", "right_knee"),
)

#: The 8-part set: the paper's 4 plus forearms and shins.
PARTS_8: tuple[LimbPart, ...] = PARTS_4 + (
    LimbPart("left_forearm", "left_elbow", "left_wrist"),
    LimbPart("right_forearm", "right_elbow", "right_wrist"),
    LimbPart("left_shin", "left_knee", "left_ankle"),
    LimbPart("right_shin", "right_knee", "right_ankle"),
)

#: The torso's sides: not limbs, but clicked joints span them too (used by ``parts = "all"``).
PARTS_TORSO: tuple[LimbPart, ...] = (
    LimbPart("shoulders", "left_shoulder", "right_shoulder"), LimbPart("hips", "left_hip", "right_hip"),
    LimbPart("left_side", "left_shoulder", "left_hip"), LimbPart("right_side", "right_shoulder", "right_hip"),
)
#: Every part a fit can use: the 8 limb parts and the torso's 4 sides.
PARTS_ALL: tuple[LimbPart, ...] = PARTS_8 + PARTS_TORSO


def parts_for(parts) -> tuple[LimbPart, ...]:
    """``4`` (paper: upper arms, thighs), ``8`` (+ forearms, shins) or ``"all"`` (+ the torso's sides), or a tuple
    of :class:`LimbPart` as is; ValueError otherwise."""
    if isinstance(parts, tuple):
        return parts
    table = {4: PARTS_4, 8: PARTS_8, "all": PARTS_ALL}
    if isinstance(parts, bool) or parts not in table:
        raise ValueError(f"parts must be 4, 8 or 'all', got {parts!r}")
    return table[parts]


COCO_BONES: tuple[tuple[str, str], ...] = tuple((p.proximal, p.distal) for p in PARTS_8) + (
    ("left_shoulder", "right_shoulder"), ("left_hip", "right_hip"),
    ("left_shoulder", "left_hip"), ("right_shoulder", "right_hip"),
    ("nose", "left_eye"), ("nose", "right_eye"), ("left_eye", "left_ear"), ("right_eye", "right_ear"),
)


def mirror_name(name: str) -> str:
    """``left_x`` <-> ``right_x``; other names unchanged."""
    if name.startswith("left_"):
        return "right_" + name[5:]
    if name.startswith("right_"):
        return "left_" + name[6:]
    return name


@dataclass(frozen=True)
class Skeleton:
    """Joint names (canonical COCO names plus extras such as ``neck`` or ``pelvis``) and bones.

    Attributes:
        joint_names: ``(J,)`` unique names, in array order.
        bones: pairs of joint names, each name in ``joint_names``.
    """

    joint_names: tuple[str, ...] = COCO17
    bones: tuple[tuple[str, str], ...] = COCO_BONES

    def __post_init__(self):
        names = tuple(self.joint_names)
        if len(set(names)) != len(names):
            raise ValueError(f"Skeleton: joint names must be unique, got {list(names)}")
        object.__setattr__(self, "joint_names", names)
        object.__setattr__(self, "bones", tuple((str(a), str(b)) for a, b in self.bones))
        unknown = sorted({j for bone in self.bones for j in bone} - set(names))
        if unknown:
            raise ValueError(f"Skeleton: bones name unknown joints {unknown}")

    @classmethod
    def coco(cls, extras: tuple[str, ...] = (), extra_bones: tuple[tuple[str, str], ...] = ()) -> "Skeleton":
        """COCO-17 with optional extra joints (e.g. ``("neck", "pelvis")``) and bones."""
        return cls(COCO17 + tuple(extras), COCO_BONES + tuple(extra_bones))

    def index(self, name: str) -> int:
        """Array position of joint ``name``; ValueError listing the joints otherwise."""
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise ValueError(f"unknown joint {name!r}; joints are {list(self.joint_names)}") from None

    def indices(self, names) -> np.ndarray:
        """``(n,)`` array positions of ``names``."""
        return np.array([self.index(n) for n in names], dtype=int)

    def part_indices(self, parts: tuple[LimbPart, ...] = PARTS_4) -> np.ndarray:
        """``(P, 2)`` (proximal, distal) joint positions of each part."""
        return np.array([[self.index(p.proximal), self.index(p.distal)] for p in parts], dtype=int)

    def mirror_permutation(self) -> np.ndarray:
        """``(J,)`` permutation that swaps every left joint with its right twin (where both exist)."""
        return np.array([self.joint_names.index(mirror_name(n)) if mirror_name(n) in self.joint_names else i
                         for i, n in enumerate(self.joint_names)], dtype=int)


_SIDES = {"l": "left", "left": "left", "r": "right", "right": "right"}


def canonical_name(name: str) -> str:
    """A free-form joint name (``LShoulder``, ``Left Shoulder``, ``shoulder_l``, ``MidHip``) -> canonical.

    Names that match no canonical joint come back lower-case with underscores, so they are kept, not lost.
    """
    spaced = re.sub(r"([a-z])([A-Z])", r"\1_\2", re.sub(r"^([LR])(?=[A-Z][a-z])", r"\1_", name.strip()))
    parts = [p for p in re.split(r"[^a-z0-9]+", spaced.lower()) if p]
    if not parts:
        return name
    aliases = {"midhip": "pelvis", "mid_hip": "pelvis", "hip_centre": "pelvis", "hip_center": "pelvis",
               "head": "head_top", "upper_neck": "neck"}
    side = None
    if parts[0] in _SIDES and len(parts) > 1:
        side, parts = _SIDES[parts[0]], parts[1:]
    elif parts[-1] in _SIDES and len(parts) > 1:
        side, parts = _SIDES[parts[-1]], parts[:-1]
    base = "_".join(parts)
    base = aliases.get(base, base)
    return f"{side}_{base}" if side else base

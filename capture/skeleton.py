"""The joint vocabulary: canonical (COCO) joint names, bones, and the limb parts used by matching."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

COCO17: tuple[str, ...] = (
    "nose", "left_eye", "right_eye", "left_ear", "right_ear",
    "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
    "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle",
)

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

"""The arrays matching needs from a teaching set, flattened over motions: ``Library``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from base.arrays import Axes
from base.joints import CANONICAL_ORDER


def union_joints(joint_sets) -> tuple[str, ...]:
    """Every joint of the given joint-name tuples: the one tuple itself when they are all equal, else the canonical
    joints in vocabulary order followed by the other (named) joints in order of first appearance."""
    joint_sets = [tuple(s) for s in joint_sets]
    if joint_sets and all(s == joint_sets[0] for s in joint_sets):
        return joint_sets[0]
    seen = list(dict.fromkeys(j for s in joint_sets for j in s))
    return tuple(j for j in CANONICAL_ORDER if j in seen) + tuple(j for j in seen if j not in CANONICAL_ORDER)


@dataclass(frozen=True, eq=False)
class Library:
    """All teaching frames of a teaching set, concatenated motion after motion.

    Attributes:
        xyz: ``(N, J, 3)`` joints of every teaching frame, metres; NaN where a frame's motion lacks the joint.
        joint_names: ``(J,)`` joint names, the union of the motions' (:func:`union_joints`).
        motion_names: ``(M,)`` motion names, in file order.
        motion_index: ``(N,)`` which motion each frame belongs to (index into ``motion_names``).
        frame_index: ``(N,)`` each frame's original frame number in its motion (before duplicate removal).
        fps: ``(M,)`` frame rate of each motion.
    """

    xyz: np.ndarray
    joint_names: tuple[str, ...]
    motion_names: tuple[str, ...]
    motion_index: np.ndarray
    frame_index: np.ndarray
    fps: np.ndarray

    def __post_init__(self):
        joints, motions = tuple(self.joint_names), tuple(self.motion_names)
        axes = Axes(J=len(joints), M=len(motions))
        object.__setattr__(self, "xyz", axes.frozen(self.xyz, "Library.xyz", ("N", "J", 3)))
        object.__setattr__(self, "joint_names", joints)
        object.__setattr__(self, "motion_names", motions)
        object.__setattr__(self, "motion_index", axes.frozen(self.motion_index, "Library.motion_index", ("N",), int))
        object.__setattr__(self, "frame_index", axes.frozen(self.frame_index, "Library.frame_index", ("N",), int))
        object.__setattr__(self, "fps", axes.frozen(self.fps, "Library.fps", ("M",)))
        n = axes.sizes["N"]
        if n and (self.motion_index.min() < 0 or self.motion_index.max() >= len(motions)):
            raise ValueError("Library.motion_index must index motion_names")
        if np.any(np.diff(self.motion_index) < 0):
            raise ValueError("Library: frames must be grouped motion after motion")

    def __len__(self) -> int:
        return self.xyz.shape[0]

    @classmethod
    def from_motions(cls, motions, frame_indices=None) -> "Library":
        """Concatenate ``Motion3D`` objects over the union of their joints (NaN where a motion lacks one);
        ``frame_indices`` default to 0..F-1."""
        motions = list(motions)
        if not motions:
            raise ValueError("Library.from_motions: no motions given")
        joints = union_joints(m.joint_names for m in motions)
        if frame_indices is None:
            frame_indices = [np.arange(m.n_frames) for m in motions]
        return cls(np.concatenate([_on_joints(m, joints) for m in motions]), joints, tuple(m.name for m in motions),
                   np.concatenate([np.full(m.n_frames, i) for i, m in enumerate(motions)]),
                   np.concatenate(frame_indices), np.array([m.fps for m in motions]))


def _on_joints(motion, joints: tuple[str, ...]) -> np.ndarray:
    """``(F, len(joints), 3)`` the motion's joints in ``joints`` order, NaN for those it lacks."""
    if motion.joint_names == joints:
        return motion.xyz
    out = np.full((motion.n_frames, len(joints), 3), np.nan)
    for j, name in enumerate(motion.joint_names):
        out[:, joints.index(name)] = motion.xyz[:, j]
    return out

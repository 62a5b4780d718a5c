"""3D joint trajectories: ``Motion3D``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from base.arrays import Axes, frozen_array
from base.errors import InputError
from base.files import atomic_path
from base.npz import names_of, read_npz, scalar_of


@dataclass(frozen=True, eq=False)
class Motion3D:
    """A motion: 3D joints per frame.

    Attributes:
        xyz: ``(F, J, 3)`` world coordinates, metres; NaN where a joint could not be reconstructed.
        joint_names: ``(J,)`` canonical joint names.
        fps: frames per second.
        name: the motion's name (e.g. ``"swing_01"``).
    """

    xyz: np.ndarray
    joint_names: tuple[str, ...]
    fps: float
    name: str = "motion"

    def __post_init__(self):
        joints = tuple(map(str, self.joint_names))
        xyz = np.asarray(self.xyz, dtype=float)
        Axes(J=len(joints)).check(xyz.shape, "Motion3D.xyz", ("F", "J", 3))
        if len(set(joints)) != len(joints):
            raise ValueError(f"Motion3D.joint_names must be unique, got {list(joints)}")
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise ValueError(f"Motion3D.fps must be positive, got {self.fps}")
        if np.isinf(xyz).any():
            raise ValueError("Motion3D.xyz contains infinite values")
        object.__setattr__(self, "xyz", frozen_array(xyz, "xyz", xyz.shape))
        object.__setattr__(self, "joint_names", joints)
        object.__setattr__(self, "fps", float(self.fps))
        object.__setattr__(self, "name", str(self.name))

    @property
    def n_frames(self) -> int:
        return self.xyz.shape[0]

    def joint(self, name: str) -> np.ndarray:
        """``(F, 3)`` trajectory of joint ``name``."""
        try:
            return self.xyz[:, self.joint_names.index(name)]
        except ValueError:
            raise ValueError(f"unknown joint {name!r}; joints are {list(self.joint_names)}") from None


def save_motion_npz(motion: Motion3D, path, **extra: np.ndarray) -> None:
    """Write ``motion`` as NPZ (``xyz``, ``joint_names``, ``fps``, ``name`` and any ``extra`` arrays), atomically."""
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, xyz=motion.xyz, joint_names=np.array(motion.joint_names), fps=np.float64(motion.fps),
                 name=np.array(motion.name), **extra)


def load_motion_npz(path) -> Motion3D:
    """Read a motion NPZ written by :func:`save_motion_npz`.

    Raises:
        FileNotFoundError, InputError: unreadable file, missing key, wrong shape (names the file).
    """
    data = read_npz(path, ("xyz", "joint_names", "fps"))
    name = str(data["name"]) if "name" in data and data["name"].shape == () else "motion"
    try:
        return Motion3D(data["xyz"], names_of(data, "joint_names", path), scalar_of(data, "fps", path), name)
    except (ValueError, TypeError) as exc:
        raise InputError(str(exc), path) from None

"""2D joint tracks from keypoint detectors or clicks: ``Tracks2D``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from base.arrays import Axes, frozen_array
from base.errors import InputError
from base.files import atomic_path
from base.npz import names_of, read_npz, scalar_of


@dataclass(frozen=True, eq=False)
class Tracks2D:
    """2D joint positions per camera and frame.

    Attributes:
        xy: ``(C, F, J, 2)`` pixels (OpenCV convention); NaN in both coordinates marks a miss.
        score: ``(C, F, J)`` detector confidence in [0, 1]; 0 where ``xy`` is NaN.
        joint_names: ``(J,)`` canonical joint names.
        camera_names: ``(C,)`` camera names, matching a ``CameraGroup``.
        fps: frames per second.
    """

    xy: np.ndarray
    score: np.ndarray
    joint_names: tuple[str, ...]
    camera_names: tuple[str, ...]
    fps: float

    def __post_init__(self):
        joints, cams = tuple(map(str, self.joint_names)), tuple(map(str, self.camera_names))
        axes = Axes(C=len(cams), J=len(joints))
        xy, score = np.array(self.xy, dtype=float), np.array(self.score, dtype=float)
        axes.check(xy.shape, "Tracks2D.xy", ("C", "F", "J", 2))
        axes.check(score.shape, "Tracks2D.score", ("C", "F", "J"))
        missing = np.isnan(xy).any(axis=-1) | ~np.isfinite(score)
        xy[missing] = np.nan
        score[missing] = 0.0
        if np.any(score < 0) or np.any(score > 1):
            raise ValueError("Tracks2D.score must lie in [0, 1]")
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise ValueError(f"Tracks2D.fps must be positive, got {self.fps}")
        for name, value in (("joint_names", joints), ("camera_names", cams)):
            if len(set(value)) != len(value):
                raise ValueError(f"Tracks2D.{name} must be unique, got {list(value)}")
        object.__setattr__(self, "xy", frozen_array(xy, "xy", xy.shape))
        object.__setattr__(self, "score", frozen_array(score, "score", score.shape))
        object.__setattr__(self, "joint_names", joints)
        object.__setattr__(self, "camera_names", cams)
        object.__setattr__(self, "fps", float(self.fps))

    @property
    def n_frames(self) -> int:
        return self.xy.shape[1]


def save_tracks_npz(tracks: Tracks2D, path) -> None:
    """Write ``tracks`` as a plain NPZ (``xy``, ``score``, ``joint_names``, ``camera_names``, ``fps``), atomically."""
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, xy=tracks.xy, score=tracks.score, joint_names=np.array(tracks.joint_names),
                 camera_names=np.array(tracks.camera_names), fps=np.float64(tracks.fps))


def load_tracks_npz(path) -> Tracks2D:
    """Read a tracks NPZ written by :func:`save_tracks_npz` (or by hand with the same keys).

    Raises:
        FileNotFoundError, InputError: unreadable file, missing key, wrong shape or values (names the file).
    """
    data = read_npz(path, ("xy", "joint_names", "camera_names", "fps"))
    xy = data["xy"]
    score = data.get("score", np.where(np.isnan(xy).any(-1), 0.0, 1.0) if xy.ndim == 4 else None)
    try:
        return Tracks2D(xy, score, names_of(data, "joint_names", path), names_of(data, "camera_names", path),
                        scalar_of(data, "fps", path))
    except (ValueError, TypeError) as exc:
        raise InputError(str(exc), path) from None

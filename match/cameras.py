"""The cameras a viewpoint fit produces: weak perspective (the paper's practical choice) and full perspective.

Both act on world (teaching-set) points, metres, and give pixels in OpenCV's convention (centre of the top-left
pixel at (0, 0), x right, y down); camera axes are OpenCV's (x right, y down, z forward).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from base.arrays import frozen_array
from base.errors import ShapeError


def _check_rotation(R: np.ndarray, who: str) -> np.ndarray:
    R = frozen_array(R, f"{who}.R", (3, 3))
    if not (np.allclose(R @ R.T, np.eye(3), atol=1e-6) and np.linalg.det(R) > 0):
        raise ValueError(f"{who}: R must be a proper rotation")
    return R


def _points(xyz) -> np.ndarray:
    xyz = np.asarray(xyz, dtype=float)
    if xyz.shape[-1:] != (3,):
        raise ShapeError("xyz", "(..., 3)", xyz.shape)
    return xyz


@dataclass(frozen=True, eq=False)
class WeakPerspectiveCamera:
    """Weak perspective (scaled orthographic) camera: ``u = s * (R @ X)[:2] + t``.

    Attributes:
        R: ``(3, 3)`` rotation cam_from_world.
        scale_px_per_m: ``s``, pixels per metre at the subject's depth.
        t_px: ``(2,)`` image translation, pixels.
    """

    R: np.ndarray
    scale_px_per_m: float
    t_px: np.ndarray

    model = "weak_perspective"

    def __post_init__(self):
        object.__setattr__(self, "R", _check_rotation(self.R, "WeakPerspectiveCamera"))
        if not (np.isfinite(self.scale_px_per_m) and self.scale_px_per_m > 0):
            raise ValueError(f"WeakPerspectiveCamera: scale must be positive, got {self.scale_px_per_m}")
        object.__setattr__(self, "scale_px_per_m", float(self.scale_px_per_m))
        object.__setattr__(self, "t_px", frozen_array(self.t_px, "WeakPerspectiveCamera.t_px", (2,)))

    def to_camera(self, xyz: np.ndarray) -> np.ndarray:
        """``(..., 3)`` world points, metres -> ``(..., 3)`` camera-frame ``R @ X`` (depth up to an offset)."""
        return _points(xyz) @ self.R.T

    def project(self, xyz: np.ndarray) -> np.ndarray:
        """``(..., 3)`` world points, metres -> ``(..., 2)`` pixels; NaN in, NaN out."""
        return self.scale_px_per_m * self.to_camera(xyz)[..., :2] + self.t_px

    def to_dict(self) -> dict:
        """JSON-safe ``{"model", "R", "scale_px_per_m", "t_px"}``."""
        return {"model": self.model, "R": self.R.tolist(), "scale_px_per_m": self.scale_px_per_m,
                "t_px": self.t_px.tolist()}


@dataclass(frozen=True, eq=False)
class PerspectiveCamera:
    """Pinhole camera without distortion: ``x = R @ X + t``, ``u = f * x[:2] / x[2] + c``.

    Attributes:
        R: ``(3, 3)`` rotation cam_from_world.
        t_m: ``(3,)`` translation cam_from_world, metres (``t_m[2]`` is about the subject's distance).
        focal_px: focal length, pixels.
        principal_px: ``(2,)`` principal point, pixels.
    """

    R: np.ndarray
    t_m: np.ndarray
    focal_px: float
    principal_px: np.ndarray

    model = "perspective"

    def __post_init__(self):
        object.__setattr__(self, "R", _check_rotation(self.R, "PerspectiveCamera"))
        if not (np.isfinite(self.focal_px) and self.focal_px > 0):
            raise ValueError(f"PerspectiveCamera: focal length must be positive, got {self.focal_px}")
        object.__setattr__(self, "focal_px", float(self.focal_px))
        object.__setattr__(self, "t_m", frozen_array(self.t_m, "PerspectiveCamera.t_m", (3,)))
        object.__setattr__(self, "principal_px", frozen_array(self.principal_px, "PerspectiveCamera.principal_px",
                                                              (2,)))

    @property
    def K(self) -> np.ndarray:
        """``(3, 3)`` intrinsic matrix, pixels."""
        (cx, cy), f = self.principal_px, self.focal_px
        return np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])

    @property
    def cam_from_world(self) -> np.ndarray:
        """``(3, 4)`` pose ``[R | t]``, metres."""
        return np.concatenate([self.R, self.t_m[:, None]], axis=1)

    def to_camera(self, xyz: np.ndarray) -> np.ndarray:
        """``(..., 3)`` world points, metres -> ``(..., 3)`` camera-frame ``R @ X + t``, metres."""
        return _points(xyz) @ self.R.T + self.t_m

    def project(self, xyz: np.ndarray) -> np.ndarray:
        """``(..., 3)`` world points, metres -> ``(..., 2)`` pixels; NaN for points at or behind the camera."""
        x = self.to_camera(xyz)
        with np.errstate(divide="ignore", invalid="ignore"):
            u = self.focal_px * x[..., :2] / x[..., 2:] + self.principal_px
        return np.where(x[..., 2:] > 0, u, np.nan)

    def to_dict(self) -> dict:
        """JSON-safe ``{"model", "K", "cam_from_world", "focal_px", "principal_px"}``."""
        return {"model": self.model, "K": self.K.tolist(), "cam_from_world": self.cam_from_world.tolist(),
                "focal_px": self.focal_px, "principal_px": self.principal_px.tolist()}

"""Calibrated camera rigs: ``CameraGroup``.

Pixel convention: OpenCV's, the centre of the top-left pixel is (0, 0). Poses are ``cam_from_world (3, 4)``
in metres: a world point X maps to camera coordinates ``R @ X + t``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from base.arrays import Axes, frozen_array
from base.errors import ShapeError
from base.poses import centers as pose_centers
from capture.cameras.anipose_toml import read_camera_tables, save_calibration
from capture.cameras.distortion import undistort_fisheye, undistort_pinhole
from capture.cameras.projection import affine2, normalised, to_pixels
from capture.cameras.qualisys import is_qualisys_path, read_qualisys


@dataclass(frozen=True, eq=False)
class CameraGroup:
    """Calibrated cameras. C cameras; OpenCV pinhole (k1, k2, p1, p2, k3) or fisheye (k1..k4).

    Attributes:
        names: ``(C,)`` unique camera names, in file order.
        K: ``(C, 3, 3)`` intrinsic matrices, pixels.
        dist: ``(C, 5)`` pinhole or ``(C, 4)`` fisheye distortion coefficients.
        cam_from_world: ``(C, 3, 4)`` world-to-camera poses, metres.
        image_wh: ``(C, 2)`` image width and height, pixels.
        fisheye: True for the OpenCV fisheye model.
    """

    names: tuple[str, ...]
    K: np.ndarray
    dist: np.ndarray
    cam_from_world: np.ndarray
    image_wh: np.ndarray
    fisheye: bool = False
    _K_inv: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        names = tuple(str(n) for n in self.names)
        c = len(names)
        if c == 0:
            raise ValueError("CameraGroup: at least one camera is needed")
        if len(set(names)) != c:
            raise ValueError(f"CameraGroup: camera names must be unique, got {list(names)}")
        axes = Axes(C=c, D=4 if self.fisheye else 5)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "fisheye", bool(self.fisheye))
        object.__setattr__(self, "K", axes.frozen(self.K, "K", ("C", 3, 3)))
        object.__setattr__(self, "dist", axes.frozen(self.dist, "dist", ("C", "D")))
        object.__setattr__(self, "cam_from_world", axes.frozen(self.cam_from_world, "cam_from_world", ("C", 3, 4)))
        object.__setattr__(self, "image_wh", axes.frozen(self.image_wh, "image_wh", ("C", 2)))
        for name in ("K", "dist", "cam_from_world", "image_wh"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise ValueError(f"CameraGroup: {name} contains NaN or infinite values")
        R = self.cam_from_world[:, :, :3]
        if not np.allclose(R @ R.transpose(0, 2, 1), np.eye(3), atol=1e-6) or np.any(np.linalg.det(R) < 0):
            raise ValueError("CameraGroup: the rotation part of cam_from_world must be a proper rotation")
        object.__setattr__(self, "_K_inv", frozen_array(np.linalg.inv(self.K), "K_inv", (c, 3, 3)))

    def __len__(self) -> int:
        return len(self.names)

    @property
    def R(self) -> np.ndarray:
        """``(C, 3, 3)`` rotations of ``cam_from_world``."""
        return self.cam_from_world[:, :, :3]

    @property
    def t(self) -> np.ndarray:
        """``(C, 3)`` translations of ``cam_from_world``, metres."""
        return self.cam_from_world[:, :, 3]

    @property
    def centers(self) -> np.ndarray:
        """``(C, 3)`` camera centres in world coordinates, metres."""
        return pose_centers(self.cam_from_world)

    def index(self, name: str) -> int:
        """Position of the camera called ``name``; ValueError naming the known cameras otherwise."""
        try:
            return self.names.index(name)
        except ValueError:
            raise ValueError(f"unknown camera {name!r}; cameras are {list(self.names)}") from None

    def subset(self, cameras) -> "CameraGroup":
        """The cameras given by index or name, in the order given."""
        idx = [c if isinstance(c, (int, np.integer)) else self.index(c) for c in cameras]
        return CameraGroup(tuple(self.names[i] for i in idx), self.K[idx], self.dist[idx],
                           self.cam_from_world[idx], self.image_wh[idx], self.fisheye)

    def to_camera(self, xyz: np.ndarray) -> np.ndarray:
        """``(..., 3)`` world points -> ``(C, ..., 3)`` camera-frame points, metres."""
        xyz = np.asarray(xyz, dtype=float)
        if xyz.shape[-1:] != (3,):
            raise ShapeError("xyz", "(..., 3)", xyz.shape)
        flat = xyz.reshape(-1, 3)
        cam = np.matmul(flat, self.R.transpose(0, 2, 1)) + self.t[:, None, :]   # 4-6x einsum's speed
        return cam.reshape((len(self),) + xyz.shape)

    def distort(self, xy_norm: np.ndarray) -> np.ndarray:
        """``(C, ..., 2)`` normalised undistorted coordinates -> ``(C, ..., 2)`` pixels, with distortion."""
        xy_norm = np.asarray(xy_norm, dtype=float)
        if xy_norm.shape[:1] != (len(self),) or xy_norm.shape[-1:] != (2,):
            raise ShapeError("xy_norm", f"({len(self)}, ..., 2)", xy_norm.shape)
        out = np.empty_like(xy_norm)
        for c in range(len(self)):
            out[c] = to_pixels(xy_norm[c], self.K[c], self.dist[c], self.fisheye)
        return out

    def project(self, xyz: np.ndarray) -> np.ndarray:
        """``(..., 3)`` world points -> ``(C, ..., 2)`` pixels, with distortion; NaN in, NaN out.

        Points on or behind a camera's image plane (z <= 0) project to NaN for that camera.
        """
        return self.distort(normalised(self.to_camera(xyz)))

    def undistort(self, xy: np.ndarray) -> np.ndarray:
        """``(C, ..., 2)`` pixels -> ``(C, ..., 2)`` normalised undistorted coordinates (x/z, y/z).

        NaN in, NaN out. The inverse of :meth:`project` up to the division by depth.
        """
        xy = np.asarray(xy, dtype=float)
        if xy.shape[:1] != (len(self),) or xy.shape[-1:] != (2,):
            raise ShapeError("xy", f"({len(self)}, ..., 2)", xy.shape)
        model = undistort_fisheye if self.fisheye else undistort_pinhole
        out = np.empty_like(xy)
        for c in range(len(self)):
            out[c] = model(affine2(xy[c], self._K_inv[c]), self.dist[c])
        return out

    @classmethod
    def load(cls, path: str | os.PathLike) -> "CameraGroup":
        """Read an Anipose/Pose2Sim calibration TOML (:mod:`capture.cameras.anipose_toml`), or a Qualisys
        ``.qca`` / ``.qca.txt`` (:mod:`capture.cameras.qualisys`, raw distortion coefficients)."""
        return cls(**(read_qualisys(path) if is_qualisys_path(path) else read_camera_tables(path)))

    def save(self, path: str | os.PathLike, metadata: dict | None = None) -> None:
        """Write an Anipose/Pose2Sim calibration TOML atomically; see :mod:`capture.cameras.anipose_toml`."""
        save_calibration(self, path, metadata)


def load_calibration(path: str | os.PathLike) -> CameraGroup:
    """Read an Anipose/Pose2Sim calibration TOML into a :class:`CameraGroup`, cameras in file order; a name
    ending ``.qca`` or ``.qca.txt`` is read by :func:`load_qualisys` (raw distortion coefficients).

    Raises:
        FileNotFoundError: no such file.
        ConfigError: unparsable TOML, a missing key, a wrong shape or a non-numeric value (names table and key).
    """
    return CameraGroup.load(path)


def load_qualisys(path: str | os.PathLike, distortion: str = "raw") -> CameraGroup:
    """Read a Qualisys ``.qca`` calibration into a :class:`CameraGroup` (see :mod:`capture.cameras.qualisys`).

    ``distortion="pose2sim"`` divides k1, k2, p1, p2 by 64 as Pose2Sim's converter does.
    """
    return CameraGroup(**read_qualisys(path, distortion))

"""Projection to pixels, written once: camera-frame points -> normalised coordinates -> lens distortion -> pixels.

:class:`~capture.cameras.group.CameraGroup`, the intrinsics fit and the bundle adjustment all project through
here. Pixels follow OpenCV (the centre of the top-left pixel is (0, 0)); the lens models are
:mod:`capture.cameras.distortion`'s.
"""

from __future__ import annotations

import numpy as np

from capture.cameras.distortion import distort_fisheye, distort_pinhole


def normalised(xc: np.ndarray) -> np.ndarray:
    """``(..., 3)`` camera-frame points -> ``(..., 2)`` ``(x/z, y/z)``; NaN at or behind the image plane (z <= 0)."""
    z = xc[..., 2:3]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(z > 0, xc[..., :2] / z, np.nan)


def affine2(xy: np.ndarray, A: np.ndarray) -> np.ndarray:
    """``xy (..., 2)`` through the top two rows of ``A (3, 3)`` (``A[:2, :2] xy + A[:2, 2]``), elementwise.

    Not ``xy @ A[:2, :2].T``: OpenBLAS multithreads that tall-skinny product from ~65 000 points on, and it then
    runs 30x slower on a busy machine (3.5 M points/s at 1 M points against 128 M at 10 000), which made
    undistorting and projecting cost more than linear time.
    """
    x, y = xy[..., 0], xy[..., 1]
    out = np.empty(np.shape(xy))
    out[..., 0] = A[0, 0] * x + A[0, 1] * y + A[0, 2]
    out[..., 1] = A[1, 0] * x + A[1, 1] * y + A[1, 2]
    return out


def to_pixels(xy: np.ndarray, K: np.ndarray, dist: np.ndarray, fisheye: bool) -> np.ndarray:
    """Normalised undistorted ``(x/z, y/z)`` -> distorted pixels.

    Args:
        xy: ``(..., 2)`` for one lens, or ``(M, 2)`` with a lens per point.
        K: ``(3, 3)`` pixels, or ``(M, 3, 3)``, one per point.
        dist: ``(5,)`` pinhole ``(k1, k2, p1, p2, k3)`` or ``(4,)`` fisheye coefficients, or ``(M, 5|4)``.
        fisheye: the OpenCV fisheye model instead of the pinhole one.

    Returns:
        Pixels, the shape of ``xy``; NaN in, NaN out.
    """
    K, dist = np.asarray(K, dtype=float), np.asarray(dist, dtype=float)
    model = distort_fisheye if fisheye else distort_pinhole
    if K.ndim == 2:
        return affine2(model(xy, dist), K)
    xd = model(xy, dist.T)                                   # each coefficient an (M,) array
    return np.stack([K[:, 0, 0] * xd[:, 0] + K[:, 0, 1] * xd[:, 1] + K[:, 0, 2],
                     K[:, 1, 1] * xd[:, 1] + K[:, 1, 2]], axis=1)


def project_camera_points(xc: np.ndarray, K: np.ndarray, dist: np.ndarray, fisheye: bool) -> np.ndarray:
    """``(..., 3)`` camera-frame points, metres -> pixels (see :func:`to_pixels` for the shapes); NaN behind."""
    return to_pixels(normalised(xc), K, dist, fisheye)

"""Linear triangulation: the confidence-weighted DLT on undistorted, normalised coordinates."""

from __future__ import annotations

import numpy as np

from capture.camera import CameraGroup
from capture.errors import ShapeError


def _check_xy(cameras: CameraGroup, xy, score):
    xy = np.asarray(xy, dtype=float)
    if xy.ndim < 2 or xy.shape[0] != len(cameras) or xy.shape[-1] != 2:
        raise ShapeError("xy", f"({len(cameras)}, ..., 2)", xy.shape)
    if score is None:
        score = np.ones(xy.shape[:-1])
    score = np.asarray(score, dtype=float)
    if score.shape != xy.shape[:-1]:
        raise ShapeError("score", str(xy.shape[:-1]), score.shape)
    return xy, score


def triangulate(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray | None = None,
                min_cameras: int = 2) -> np.ndarray:
    """Triangulate 2D observations by the weighted linear DLT.

    Each observation is undistorted to normalised coordinates (x, y), giving the two rows
    ``x P3 - P1`` and ``y P3 - P2`` of the camera's ``cam_from_world`` P, weighted by its score. The point is
    the right singular vector of the stacked system with the smallest singular value.

    Args:
        cameras: the C calibrated cameras.
        xy: ``(C, ..., 2)`` pixels; NaN marks a missing observation.
        score: ``(C, ...)`` confidences >= 0 (weights); default all 1. Zero weight means unused.
        min_cameras: fewer observing cameras (with positive weight) than this gives NaN.

    Returns:
        ``(..., 3)`` world points, metres; NaN where fewer than ``min_cameras`` cameras saw the point.

    Raises:
        ShapeError: ``xy`` or ``score`` does not match the cameras.
    """
    xy, score = _check_xy(cameras, xy, score)
    batch = xy.shape[1:-1]
    norm = cameras.undistort(xy).reshape(len(cameras), -1, 2)            # (C, N, 2)
    w = np.where(np.isnan(norm).any(-1), 0.0, np.nan_to_num(score.reshape(len(cameras), -1)))
    w = np.clip(w, 0.0, None)
    norm = np.nan_to_num(norm)
    P = cameras.cam_from_world                                            # (C, 3, 4)
    rows_x = norm[..., 0, None] * P[:, None, 2] - P[:, None, 0]           # (C, N, 4)
    rows_y = norm[..., 1, None] * P[:, None, 2] - P[:, None, 1]
    w2 = (w * w)[..., None, None]
    M = (w2 * (rows_x[..., :, None] * rows_x[..., None, :] + rows_y[..., :, None] * rows_y[..., None, :])).sum(0)
    _, vecs = np.linalg.eigh(M)                                           # ascending eigenvalues
    Xh = vecs[..., :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        X = Xh[:, :3] / Xh[:, 3:4]
    seen = (w > 0).sum(0)
    X[(seen < min_cameras) | ~np.isfinite(X).all(-1)] = np.nan
    return X.reshape(batch + (3,))


def reprojection_error(cameras: CameraGroup, xyz: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Pixel distance between observations and the projections of ``xyz``.

    Args:
        xyz: ``(..., 3)`` world points, metres.
        xy: ``(C, ..., 2)`` observed pixels.

    Returns:
        ``(C, ...)`` pixels; NaN where either side is missing.
    """
    proj = cameras.project(xyz)
    xy = np.asarray(xy, dtype=float)
    if xy.shape != proj.shape:
        raise ShapeError("xy", str(proj.shape), xy.shape)
    return np.linalg.norm(proj - xy, axis=-1)

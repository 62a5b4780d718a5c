"""Triangulating points: the front door (:func:`triangulate`) and reprojection errors.

:func:`triangulate` picks the plain weighted DLT (:mod:`triangulate.dlt`), DLT + Gauss-Newton, or the robust
camera selection (:mod:`triangulate.robust`); both of those build on :mod:`triangulate.dlt`.
"""

from __future__ import annotations

import numpy as np

from base.errors import ShapeError
from capture.cameras.group import CameraGroup
from triangulate.dlt import dlt_points, triangulate_points
from triangulate.observations import check_xy, prepare
from triangulate.robust import triangulate_robust


def triangulate(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray | None = None, min_cameras: int = 2,
                *, robust: bool = False, max_reproj_error_px: float = 10.0, gauss_newton_iters: int = 0) -> np.ndarray:
    """Triangulate 2D observations by the confidence-weighted linear DLT.

    Each observation is undistorted to normalised coordinates; the weighted DLT is solved in closed form for
    the whole batch at once. Optionally the result is refined by Gauss-Newton on the pixel reprojection error
    (the maximum-likelihood point for Gaussian pixel noise of std ``1 / score``), and ``robust`` drops
    cameras that disagree (:func:`triangulate.robust.triangulate_robust`).

    Args:
        cameras: the C calibrated cameras.
        xy: ``(C, ..., 2)`` pixels; NaN marks a missing observation.
        score: ``(C, ...)`` confidences >= 0 (weights); default all 1. Zero weight means unused.
        min_cameras: fewer observing (robust: consistent) cameras than this gives NaN; at least 2 are needed.
        robust: gate each camera on its reprojection error, keeping the largest consistent camera set.
        max_reproj_error_px: the robust gate, pixels.
        gauss_newton_iters: Gauss-Newton steps on the reprojection error after the DLT (0: plain DLT).

    Returns:
        ``(..., 3)`` world points, metres; NaN where fewer than ``min_cameras`` cameras saw the point.

    Raises:
        ShapeError: ``xy`` or ``score`` does not match the cameras.
    """
    if robust:
        return triangulate_robust(cameras, xy, score, min_cameras=min_cameras, gauss_newton_iters=gauss_newton_iters,
                                  max_reproj_error_px=max_reproj_error_px).xyz
    if gauss_newton_iters > 0:
        return triangulate_points(cameras, xy, score, min_cameras=min_cameras,
                                  gauss_newton_iters=gauss_newton_iters).xyz
    obs = prepare(cameras, xy, score)
    return dlt_points(cameras, obs, min_cameras).reshape(obs.batch + (3,))


def reprojection_error(cameras: CameraGroup, xyz: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Pixel distance between observations and the projections of ``xyz`` (with distortion).

    Args:
        xyz: ``(..., 3)`` world points, metres.
        xy: ``(C, ..., 2)`` observed pixels.

    Returns:
        ``(C, ...)`` pixels; NaN where either side is missing.
    """
    proj = cameras.project(xyz)
    xy, _ = check_xy(cameras, xy, None)
    if xy.shape != proj.shape:
        raise ShapeError("xy", str(proj.shape), xy.shape)
    return np.linalg.norm(proj - xy, axis=-1)

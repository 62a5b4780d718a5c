"""Triangulating points: the front door (:func:`triangulate`) and reprojection errors.

:func:`triangulate` picks the plain weighted DLT (:mod:`triangulate.dlt`), DLT + Gauss-Newton, or the robust
camera selection (:mod:`triangulate.robust`); both of those build on :mod:`triangulate.dlt`.
"""

from __future__ import annotations

import numpy as np

from base.errors import ShapeError
from capture.cameras.group import CameraGroup
from triangulate.config import TriangulateConfig
from triangulate.dlt import dlt_points, triangulate_points
from triangulate.observations import check_xy, prepare
from triangulate.robust import triangulate_robust


def triangulate(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray | None = None,
                conf: TriangulateConfig | None = None) -> np.ndarray:
    """Triangulate 2D observations by the confidence-weighted linear DLT, as ``conf`` says.

    Each observation is undistorted to normalised coordinates; the weighted DLT is solved in closed form for
    the whole batch at once. ``conf.gauss_newton_iters`` steps then refine it on the pixel reprojection error
    (the maximum-likelihood point for Gaussian pixel noise of std ``1 / score``), and ``conf.robust`` drops
    cameras that disagree by more than ``conf.max_reproj_error_px`` (:func:`triangulate.robust.triangulate_robust`).
    ``TriangulateConfig(robust=False, gauss_newton_iters=0)`` is the plain DLT.

    Args:
        cameras: the C calibrated cameras.
        xy: ``(C, ..., 2)`` pixels; NaN marks a missing observation.
        score: ``(C, ...)`` confidences >= 0 (weights); default all 1. Zero weight means unused.
        conf: the ``[triangulate]`` table (None: its defaults, robust with one Gauss-Newton step); its
            ``min_cameras``, ``robust``, ``max_reproj_error_px`` and ``gauss_newton_iters`` are used.

    Returns:
        ``(..., 3)`` world points, metres; NaN where fewer than ``min_cameras`` (consistent) cameras saw the point.

    Raises:
        ShapeError: ``xy`` or ``score`` does not match the cameras.
    """
    conf = TriangulateConfig() if conf is None else conf
    if conf.robust:
        return triangulate_robust(cameras, xy, score, conf).xyz
    if conf.gauss_newton_iters > 0:
        return triangulate_points(cameras, xy, score, min_cameras=conf.min_cameras,
                                  gauss_newton_iters=conf.gauss_newton_iters).xyz
    obs = prepare(cameras, xy, score)
    return dlt_points(cameras, obs, conf.min_cameras).reshape(obs.batch + (3,))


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

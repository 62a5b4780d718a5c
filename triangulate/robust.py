"""Robust triangulation: per point, keep the largest set of cameras that agree, then re-solve.

Every point is first triangulated from all its cameras. Where every camera's reprojection error is within the
gate the set is already consistent and kept. Elsewhere each camera pair proposes a point; the proposal with
the **most** cameras within the gate wins (ties: the smallest sum of squared inlier errors), and the point is
re-solved from that inlier set, twice (inliers of the re-solved point). Choosing the lowest-mean-error subset
instead would prefer 2-camera fits, which always fit best and triangulate worst.

Vectorised over points; the only Python loops run over the C (C - 1) / 2 camera pairs.
"""

from __future__ import annotations

import itertools
import logging

import numpy as np

from capture.cameras.group import CameraGroup
from triangulate.config import TriangulateConfig
from triangulate.dlt import Triangulation, camera_terms, finish_points, solve_normal
from triangulate.observations import Observations, prepare, squared_errors, whitening

log = logging.getLogger(__name__)


def _errors(cameras: CameraGroup, X: np.ndarray, obs: Observations, M: np.ndarray) -> np.ndarray:
    """``(n, C)`` pixel errors of points ``X (n, 3)``; inf where unobserved or NaN, so never an inlier."""
    err = np.sqrt(squared_errors(cameras, X, obs.u, M))
    return np.where(obs.seen & np.isfinite(err), err, np.inf)


def _best_pair_inliers(cameras, obs, M, terms, gate):
    """``(n, C)`` inliers of the best camera-pair proposal for each point: most inliers, then least error."""
    n, c = obs.w.shape
    best_count = np.zeros(n, dtype=int)
    best_cost = np.full(n, np.inf)
    best = np.zeros((n, c), dtype=bool)
    for i, j in itertools.combinations(range(c), 2):
        both = obs.seen[:, i] & obs.seen[:, j]
        if not both.any():
            continue
        X = solve_normal(terms[:, i] + terms[:, j])
        err = _errors(cameras, X, obs, M)
        inlier = (err <= gate) & both[:, None]
        count = inlier.sum(1)
        cost = np.where(inlier, err * err, 0.0).sum(1)
        better = (count > best_count) | ((count == best_count) & (cost < best_cost) & (count > 0))
        best_count = np.where(better, count, best_count)
        best_cost = np.where(better, cost, best_cost)
        best[better] = inlier[better]
    return best


def _resolve(cameras, obs, M, terms, inliers, gate):
    """Re-solve the points from ``inliers (n, C)``; returns the points and the inliers of the result."""
    X = solve_normal(np.where(inliers[..., None], terms, 0.0).sum(1))
    return X, _errors(cameras, X, obs, M) <= gate


def triangulate_robust(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray | None = None,
                       conf: TriangulateConfig | None = None) -> Triangulation:
    """Triangulate, dropping cameras whose reprojection error exceeds ``max_reproj_error_px``.

    Args:
        cameras: the C calibrated cameras.
        xy: ``(C, ..., 2)`` pixels; NaN marks a missing observation.
        score: ``(C, ...)`` confidences >= 0 (DLT weights); default all 1.
        conf: the ``[triangulate]`` table (None: its defaults): ``max_reproj_error_px``, the gate on a camera's
            reprojection error (pixels); ``min_cameras``, below which a point is NaN (a 2-camera point whose two
            rays disagree by more than the gate cannot say which camera is wrong, and is NaN too);
            ``gauss_newton_iters``, steps on the inliers' pixel error after the linear solve.

    Returns:
        A :class:`~triangulate.dlt.Triangulation`; ``used`` marks the inlier cameras.

    Raises:
        ShapeError: ``xy`` or ``score`` does not match the cameras.
    """
    conf = TriangulateConfig() if conf is None else conf
    max_reproj_error_px, min_cameras = conf.max_reproj_error_px, conf.min_cameras
    obs = prepare(cameras, xy, score)
    M = whitening(cameras, obs.u)
    terms = camera_terms(cameras, obs)                             # (N, C, 9)
    n_seen = obs.seen.sum(1)
    X = solve_normal(terms.sum(1))
    X[n_seen < 2] = np.nan
    used = _errors(cameras, X, obs, M) <= max_reproj_error_px
    doubtful = np.flatnonzero((used.sum(1) < n_seen) & (n_seen >= 2))
    if doubtful.size:
        sub, sub_M, sub_terms = obs.take(doubtful), M[doubtful], terms[doubtful]
        inliers = _best_pair_inliers(cameras, sub, sub_M, sub_terms, max_reproj_error_px)
        for _ in range(2):
            X_d, inliers = _resolve(cameras, sub, sub_M, sub_terms, inliers, max_reproj_error_px)
        X[doubtful], used[doubtful] = X_d, inliers
    log.debug("robust triangulation: %d of %d points had a camera beyond %.1f px; %.1f%% of observations dropped",
              doubtful.size, len(X), max_reproj_error_px, 100 * (1 - used.sum() / max(int(obs.seen.sum()), 1)))
    return finish_points(cameras, X, obs, used, max(min_cameras, 2), conf.gauss_newton_iters, M)

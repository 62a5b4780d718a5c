"""Triangulation with quality numbers, in chunks on :mod:`triangulate.planar`'s kernels: :func:`triangulate_robust`
(the path of ``triangulate_tracks``, the CLI and the run), :func:`triangulate_points` (its ``robust = false``)
and :func:`measure_gate`.

Both triangulations return a :class:`~triangulate.dlt.Triangulation`: points, the errors of every
observation, the cameras used and covariances. The points go through in chunks of ``_CHUNK`` in the
cameras-first ``(C, n)`` layout, so the cost is linear in their number and the temporaries are a chunk's; the
results are written chunk by chunk. The robust one takes two passes over the data. The first finishes every
point as if all its cameras agreed (the all-camera DLT, Gauss-Newton on it, errors, covariance) and keeps the
errors of its DLT point, on which the noise gate is measured (``gate = "noise"`` with none passed: the gate of
the whole call, as :mod:`triangulate.robust` describes). The second takes the points with an observation
beyond the gate ("doubtful"), observes them again, settles their cameras
(:func:`triangulate.chunks.settle_inliers`: the camera-pair search and two re-solves) and finishes them on
their inliers, replacing their rows. The results equal those of the points-first code this replaced
(tests/support/points_first.py) to float round-off, at ~4x its speed.
"""

from __future__ import annotations

import logging

import numpy as np

from capture.cameras.group import CameraGroup
from triangulate.chunks import CHUNK as _CHUNK
from triangulate.chunks import coded, gate_limit, gauss_newton, observations, observe, settle_inliers
from triangulate.config import TriangulateConfig
from triangulate.dlt import Triangulation
from triangulate.observations import check_xy
from triangulate.planar import (
    Planar,
    Residuals,
    cofactors,
    hessian_rows,
    matmul_cols,
    residuals,
    rig,
    scratch,
    scratch_pool,
)
from triangulate.robust import gate_from_errors, group_count

log = logging.getLogger(__name__)

_SYM9 = [0, 1, 2, 1, 3, 4, 2, 4, 5]  # a symmetric 3x3 matrix, row-major, from its 6 unique entries


def normal_matrix(cameras: CameraGroup, obs: Planar, res: Residuals, weight2: np.ndarray) -> np.ndarray:
    """``(6, n)`` unique entries of the Gauss-Newton normal matrix ``J^T J`` (px^2 / m^2) of the points whose
    residuals are ``res``, weighted by ``weight2 (C, n)`` (:func:`triangulate.planar.gauss_newton_step`'s
    matrix, without the step); observations with a non-finite error add nothing."""
    c, n = weight2.shape
    w2, s0, s1, t = (scratch(f"q_{k}", (c, n)) for k in ("w2", "s0", "s1", "t"))
    np.multiply(res.inv_z, res.inv_z, out=w2)
    w2 *= weight2
    a, b = res.a, res.b
    if not np.isfinite(np.sum(res.err2)):            # one pass; an overflow only takes this slower branch
        fin = np.isfinite(res.err2)
        np.copyto(w2, 0.0, where=~fin)
        a, b = np.where(fin, a, 0.0), np.where(fin, b, 0.0)
    G = hessian_rows(obs.M, a, b, w2, scratch("q_G", (c, 6, n)), s0, s1, t)
    return matmul_cols(rig(cameras).hessian, G.reshape(6 * c, n), scratch("q_H", (6, n)))


def inverse_rows(H: np.ndarray) -> np.ndarray:
    """``(6, n)`` unique entries of the inverses of the symmetric 3x3 matrices ``H (6, n)`` (upper triangle,
    row-major); NaN where singular (:func:`triangulate.dlt.solve_normal`'s test). A scratch array."""
    out, t = scratch("q_inv", H.shape), scratch("q_inv_t", H.shape[1:])
    det, ok = cofactors(H, out)
    with np.errstate(divide="ignore", invalid="ignore"):
        np.divide(1.0, det, out=t)
    np.copyto(t, np.nan, where=~ok)
    out *= t
    return out


class _Outputs:
    """The call's result arrays, filled chunk by chunk: points ``(N, 3)``, used and errors ``(C, N)`` and the
    covariances ``(N, 3, 3)``."""

    def __init__(self, c: int, n: int):
        self.xyz, self.cov = np.empty((n, 3)), np.empty((n, 3, 3))
        self.used, self.err = np.empty((c, n), dtype=bool), np.empty((c, n))

    def finish(self, cameras: CameraGroup, where, X: np.ndarray, obs: Planar, res: Residuals, used: np.ndarray,
               iterations: int, min_cameras: int) -> None:
        """Gauss-Newton on the ``used (C, n)`` observations from ``X (3, n)`` (residuals ``res``), then the
        errors of every observation and the covariances at the result, into the rows ``where`` (a slice or
        indices); NaN where fewer than ``min_cameras`` are used or the point is not finite."""
        X, weight2 = gauss_newton(cameras, X, obs, res, used, iterations)
        if iterations:
            res = residuals(cameras, X, obs.x, obs.y, obs.M)
        cov = inverse_rows(normal_matrix(cameras, obs, res, weight2))
        bad = (used.sum(0) < min_cameras) | ~np.isfinite(X).all(0)
        with np.errstate(invalid="ignore"):
            err = np.sqrt(res.err2, out=scratch("q_err", res.err2.shape))
        if bad.any():
            X = np.where(bad, np.nan, X)
            err[:, bad] = np.nan
            cov[:, bad] = np.nan
            used = used & ~bad
        np.copyto(err, np.nan, where=~obs.seen)
        self.xyz[where] = X.T
        self.used[:, where] = used
        self.err[:, where] = err
        self.cov.reshape(-1, 9)[where] = cov[_SYM9].T

    def result(self, batch: tuple[int, ...]) -> Triangulation:
        c = self.used.shape[0]
        return Triangulation(self.xyz.reshape(batch + (3,)), self.used.reshape((c,) + batch),
                             self.err.reshape((c,) + batch), self.cov.reshape(batch + (3, 3)))


def triangulate_points(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray | None = None, *,
                       min_cameras: int, gauss_newton_iters: int) -> Triangulation:
    """Weighted DLT of every point (all observing cameras), with errors, cameras used and covariances.

    Args and raises: as :func:`triangulate.points.triangulate`, with ``min_cameras`` and ``gauss_newton_iters``
    as in the ``[triangulate]`` table. Returns a :class:`~triangulate.dlt.Triangulation`.
    """
    xy, score = check_xy(cameras, xy, score)
    c = len(cameras)
    out = _Outputs(c, xy[0, ..., 0].size)
    with scratch_pool():
        _first_pass(cameras, xy.reshape(c, -1, 2), score.reshape(c, -1), out, min_cameras, gauss_newton_iters,
                    min_cameras, keep=False)
    return out.result(xy.shape[1:-1])


def triangulate_robust(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray | None = None,
                       conf: TriangulateConfig | None = None, gate: np.ndarray | None = None) -> Triangulation:
    """Triangulate, dropping cameras whose reprojection error exceeds the gate (:mod:`triangulate.robust`
    describes the camera selection and the gate; the module docstring, the passes).

    Args:
        cameras: the C calibrated cameras.
        xy: ``(C, ..., 2)`` pixels; NaN marks a missing observation. With two or more batch axis the last is
            the joint, and the noise gate is measured per joint.
        score: ``(C, ...)`` confidences >= 0 (DLT weights); default all 1.
        conf: the ``[triangulate]`` table (None: its defaults): ``gate``, ``gate_sigmas``, ``min_gate_px`` and
            ``max_reproj_error_px`` set the gate; ``min_cameras``, below which a point is NaN (a 2-camera point
            whose two rays disagree by more than the gate cannot say which camera is wrong, and is NaN too);
            ``gauss_newton_iters``, steps on the inliers' pixel error after the linear solve.
        gate: ``(C, G)`` a gate measured beforehand (:func:`measure_gate`, e.g. on a sample of a long clip), px;
            None: measured on ``xy`` itself (``gate = "noise"``) or ``max_reproj_error_px`` (``"fixed"``).

    Returns:
        A :class:`~triangulate.dlt.Triangulation`; ``used`` marks the inlier cameras.

    Raises:
        ShapeError: ``xy`` or ``score`` does not match the cameras.
    """
    conf = TriangulateConfig() if conf is None else conf
    xy, score = check_xy(cameras, xy, score)
    c, batch = len(cameras), xy.shape[1:-1]
    flat_xy, flat_score = xy.reshape(c, -1, 2), score.reshape(c, -1)
    joints = group_count(batch)
    if gate is None and conf.gate == "fixed":
        gate = np.full((c, 1), conf.max_reproj_error_px)
    out, min_cameras = _Outputs(c, flat_xy.shape[1]), max(conf.min_cameras, 2)
    with scratch_pool():
        lin_err = _first_pass(cameras, flat_xy, flat_score, out, 2, conf.gauss_newton_iters, min_cameras)
        gate = gate_from_errors(lin_err.T, batch, conf) if gate is None else np.asarray(gate, dtype=float)
        idx = _doubtful(lin_err, gate, joints)
        for start in range(0, len(idx), _CHUNK):
            part = idx[start:start + _CHUNK]
            obs = observations(cameras, flat_xy[:, part], flat_score[:, part])
            X, inliers = settle_inliers(cameras, obs, gate_limit(gate, part % joints))
            res = residuals(cameras, X, obs.x, obs.y, obs.M)
            out.finish(cameras, part, X, obs, res, inliers, conf.gauss_newton_iters, min_cameras)
    if log.isEnabledFor(logging.DEBUG):                # its numbers cost passes over the whole call's arrays
        log.debug("robust triangulation: %d of %d points had a camera beyond the gate (median %.1f px); %.1f%% of "
                  "observations dropped", idx.size, len(out.xyz), float(np.median(gate)),
                  100 * (1 - out.used.sum() / max(int((~np.isnan(lin_err)).sum()), 1)))
    return out.result(batch)


def measure_gate(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray | None,
                 conf: TriangulateConfig) -> np.ndarray:
    """The noise gate ``(C, G)`` px of observations ``xy (C, ..., 2)``, confidences ``score (C, ...)`` (None:
    ones), from the errors of their all-camera DLT points (:mod:`triangulate.robust`); G is the size of the
    last batch axis, or 1. ShapeError on mismatched input."""
    xy, score = check_xy(cameras, xy, score)
    c = len(cameras)
    flat_xy, flat_score = xy.reshape(c, -1, 2), score.reshape(c, -1)
    err = np.empty(flat_score.shape)
    with scratch_pool():
        for start in range(0, err.shape[1], _CHUNK):
            part = slice(start, start + _CHUNK)
            obs, _, _, chunk_err = observe(cameras, flat_xy[:, part], flat_score[:, part], 2)
            err[:, part] = coded(chunk_err, obs.seen)
    return gate_from_errors(err.T, xy.shape[1:-1], conf)


def _first_pass(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray, out: _Outputs, linear_min: int,
                iterations: int, min_cameras: int, keep: bool = True) -> np.ndarray | None:
    """Every point of ``xy (C, n, 2)`` finished on all its cameras, into ``out``: the DLT (NaN below
    ``linear_min`` cameras), ``iterations`` Gauss-Newton steps, errors and covariances. Returns the errors
    ``(C, n)`` of the DLT points, coded as :func:`triangulate.chunks.coded` (``keep``; else None)."""
    lin_err = np.empty(score.shape) if keep else None
    for start in range(0, score.shape[1], _CHUNK):
        part = slice(start, start + _CHUNK)
        obs, X, res, err = observe(cameras, xy[:, part], score[:, part], linear_min)
        res = residuals(cameras, X, obs.x, obs.y, obs.M) if res is None else res     # the C kernel's: none
        if keep:
            lin_err[:, part] = coded(err, obs.seen)
        out.finish(cameras, part, X, obs, res, obs.seen & np.isfinite(X).all(0), iterations, min_cameras)
    return lin_err


def _doubtful(lin_err: np.ndarray, gate: np.ndarray, joints: int) -> np.ndarray:
    """``(k,)`` the points seen by 2 or more cameras with an observation beyond the gate, or of no finite
    error: those whose all-camera finish is replaced (as the points-first search chose them)."""
    n = lin_err.shape[1]
    out = np.zeros(n, dtype=bool)
    step = max(1, _CHUNK // joints) * joints           # whole joint rows: every block has the same gate columns
    limit = gate if gate.shape[1] == 1 else gate_limit(gate, np.arange(min(step, n)) % joints)
    for start in range(0, n, step):
        err = lin_err[:, start:start + step]
        seen = ~np.isnan(err)
        with np.errstate(invalid="ignore"):
            beyond = seen & ~(err <= limit[:, :err.shape[1]])
        out[start:start + step] = beyond.any(0) & (seen.sum(0) >= 2)
    return np.flatnonzero(out)

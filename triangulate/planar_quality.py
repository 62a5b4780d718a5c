"""Triangulation with quality numbers in the planar layout: :func:`triangulate.robust.triangulate_robust` and
:func:`triangulate.dlt.triangulate_points` run through here.

Both return a :class:`~triangulate.dlt.Triangulation` (points, per-observation errors, the cameras used, the
covariances). The points go in chunks of ``_CHUNK`` through :mod:`triangulate.planar`'s kernels, so the cost
and the temporaries are those of a chunk, whatever the number of points; the outputs are written chunk by
chunk. Robust: every point is first finished as if all its cameras agreed (Gauss-Newton on them, errors,
covariance); the points where a camera lies beyond the gate ("doubtful") are then observed again, settled by
:func:`triangulate.chunks.settle_inliers` (the camera-pair search and two re-solves) and finished on their
inliers, replacing their rows. The noise gate (``gate = "noise"`` and none passed) is measured on the errors
of every point's all-camera fit, kept from the first pass, so it is the gate of the whole call, as before.
"""

from __future__ import annotations

import logging

import numpy as np

from capture.cameras.group import CameraGroup
from triangulate.chunks import linear_points, settle_inliers
from triangulate.dlt import _DEGENERATE, Triangulation
from triangulate.observations import check_xy
from triangulate.planar import (
    Planar,
    Residuals,
    gauss_newton_step,
    matmul_cols,
    prepare_planar,
    residuals,
    rig,
    scratch,
    scratch_pool,
)

log = logging.getLogger(__name__)

_CHUNK = 8192  # points per chunk: the (C, 8192) rows of triangulate.planar stay in the L2 cache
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
    m0, m1, m2 = obs.M
    np.multiply(m0, a, out=s0)
    s0 += np.multiply(m1, b, out=t)
    np.multiply(m1, a, out=s1)
    s1 += np.multiply(m2, b, out=t)
    G = scratch("q_G", (c, 6, n))                     # entries 2 and 4 negated (see triangulate.planar._Rig)
    np.multiply(m0, w2, out=G[:, 0])
    np.multiply(m1, w2, out=G[:, 1])
    np.multiply(s0, w2, out=G[:, 2])
    np.multiply(m2, w2, out=G[:, 3])
    np.multiply(s1, w2, out=G[:, 4])
    s0 *= a
    s0 += np.multiply(b, s1, out=t)
    np.multiply(s0, w2, out=G[:, 5])
    return matmul_cols(rig(cameras).hessian, G.reshape(6 * c, n), scratch("q_H", (6, n)))


def inverse_rows(H: np.ndarray) -> np.ndarray:
    """``(6, n)`` unique entries of the inverses of the symmetric 3x3 matrices ``H (6, n)`` (upper triangle,
    row-major); NaN where singular (:func:`triangulate.dlt.solve_normal`'s test)."""
    a, b, c, d, e, f = H
    out = np.stack([d * f - e * e, c * e - b * f, b * e - c * d, a * f - c * c, b * c - a * e, a * d - b * b])
    det = a * out[0] + b * out[1] + c * out[2]
    with np.errstate(divide="ignore", invalid="ignore"):
        out *= 1.0 / np.where(np.abs(det) > _DEGENERATE * np.abs(a * d * f), det, np.nan)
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
        weight2 = np.multiply(obs.w, used, out=scratch("q_weight2", used.shape))
        weight2 *= weight2
        for step in range(iterations):
            if step:
                res = residuals(cameras, X, obs.x, obs.y, obs.M)
            X = gauss_newton_step(cameras, X, obs, res, weight2, f"_gn{step % 2}")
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


def _limit(gate: np.ndarray, idx: np.ndarray, joints: int) -> np.ndarray:
    """``(C, len(idx))`` the gate (px) of the flat points ``idx``: the column of each one's joint."""
    return gate[:, (idx % joints) % gate.shape[1]]


def _beyond(err: np.ndarray, seen: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """``(n,)`` points seen by 2 or more cameras with an observation beyond ``limit`` (or of no finite error)."""
    with np.errstate(invalid="ignore"):
        out = (seen & ~(err <= limit)).any(0)
    return out & (seen.sum(0) >= 2)


def _coded(err: np.ndarray, seen: np.ndarray) -> np.ndarray:
    """Errors ``(C, n)`` as the noise gate reads them: NaN unobserved, inf observed without a finite error."""
    return np.where(seen, np.where(np.isfinite(err), err, np.inf), np.nan)


def linear_errors(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray) -> np.ndarray:
    """``(C, n)`` pixel errors of the all-camera DLT points of ``xy (C, n, 2)``, ``score (C, n)``, coded as
    :func:`_coded` (the input of :func:`triangulate.robust.gate_from_errors`), chunk by chunk."""
    out = np.empty(xy.shape[:2])
    with scratch_pool():
        for start in range(0, xy.shape[1], _CHUNK):
            part = slice(start, start + _CHUNK)
            obs = prepare_planar(cameras, xy[:, part], score[:, part])
            out[:, part] = _coded(linear_points(cameras, obs)[2], obs.seen)
    return out


def triangulate_planar(cameras: CameraGroup, xy, score, *, min_cameras: int, gauss_newton_iters: int,
                       conf=None, gate: np.ndarray | None = None) -> Triangulation:
    """Triangulate ``xy (C, ..., 2)`` (confidences ``score (C, ...)``, None: ones) with errors, cameras used
    and covariances: the weighted DLT of all observing cameras (``conf`` None), or robust (``conf`` the
    ``[triangulate]`` table, ``gate`` as in :func:`triangulate.robust.triangulate_robust`). ShapeError on
    mismatched input."""
    xy, score = check_xy(cameras, xy, score)
    c, batch = len(cameras), xy.shape[1:-1]
    flat_xy, flat_score = xy.reshape(c, -1, 2), score.reshape(c, -1)
    n = flat_xy.shape[1]
    joints = batch[-1] if len(batch) >= 2 else 1
    out = _Outputs(c, n)
    if conf is not None and gate is None and conf.gate == "fixed":
        gate = np.full((c, 1), conf.max_reproj_error_px)
    gate = None if gate is None else np.asarray(gate, dtype=float)
    lin_err = np.empty((c, n)) if conf is not None and gate is None else None
    doubtful, n_seen = np.zeros(n, dtype=bool), 0
    with scratch_pool():
        for start in range(0, n, _CHUNK):
            part = slice(start, min(start + _CHUNK, n))
            obs = prepare_planar(cameras, flat_xy[:, part], flat_score[:, part])
            X, res, err = linear_points(cameras, obs, 2 if conf is not None else min_cameras)
            n_seen += int(obs.seen.sum())
            if lin_err is not None:
                lin_err[:, part] = _coded(err, obs.seen)
            elif conf is not None:
                doubtful[part] = _beyond(err, obs.seen, _limit(gate, np.arange(part.start, part.stop), joints))
            used = obs.seen & np.isfinite(X).all(0)
            out.finish(cameras, part, X, obs, res, used, gauss_newton_iters, min_cameras)
        if conf is None:
            return out.result(batch)
        if lin_err is not None:
            from triangulate.robust import gate_from_errors

            gate = gate_from_errors(lin_err.T, batch, conf)
            for start in range(0, n, _CHUNK):
                part = slice(start, min(start + _CHUNK, n))
                seen = ~np.isnan(lin_err[:, part])
                doubtful[part] = _beyond(lin_err[:, part], seen, _limit(gate, np.arange(part.start, part.stop),
                                                                        joints))
        idx = np.flatnonzero(doubtful)
        for start in range(0, len(idx), _CHUNK):
            part = idx[start:start + _CHUNK]
            obs = prepare_planar(cameras, flat_xy[:, part], flat_score[:, part])
            X, inliers = settle_inliers(cameras, obs, _limit(gate, part, joints))
            res = residuals(cameras, X, obs.x, obs.y, obs.M)
            out.finish(cameras, part, X, obs, res, inliers, gauss_newton_iters, min_cameras)
    log.debug("robust triangulation: %d of %d points had a camera beyond the gate (median %.1f px); %.1f%% of "
              "observations dropped", idx.size, n, float(np.median(gate)),
              100 * (1 - out.used.sum() / max(n_seen, 1)))
    return out.result(batch)

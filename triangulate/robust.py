"""Robust triangulation: per point, keep the largest set of cameras that agree, then re-solve.

Every point is first triangulated from all its cameras. Where every camera's reprojection error is within the
gate the set is already consistent and kept. Elsewhere each camera pair proposes a point; the proposal with
the **most** cameras within the gate wins (ties: the smallest sum of squared inlier errors), and the point is
re-solved from that inlier set, twice (inliers of the re-solved point). Choosing the lowest-mean-error subset
instead would prefer 2-camera fits, which always fit best and triangulate worst.

The gate (``conf.gate``): ``"noise"`` (the default) measures each camera's noise for each joint from the
residuals of the all-camera fit (the median error, read as a Rayleigh median: ``sigma = median / sqrt(2 ln 2)``)
and gates at ``gate_sigmas`` such sigmas, at least ``min_gate_px``. A camera whose calibration or detector is
worse than the others' (real rigs reproject at 5-25 px per camera) then keeps its good observations, and a
precise camera still loses its gross outliers. ``"fixed"`` gates every observation at ``max_reproj_error_px``.

Vectorised over points; the only Python loops run over the C (C - 1) / 2 camera pairs.
"""

from __future__ import annotations

import itertools
import logging

import numpy as np

from capture.cameras.group import CameraGroup
from triangulate.config import TriangulateConfig
from triangulate.dlt import Triangulation, camera_terms, finish_points, gauss_newton_points, solve_normal
from triangulate.observations import Observations, matmul_rows, prepare, squared_errors, whitening

log = logging.getLogger(__name__)

RAYLEIGH_MEDIAN = float(np.sqrt(2 * np.log(2)))  # median of |e| for 2D Gaussian noise of unit sigma per axis
_MIN_SAMPLES = 10  # fewest errors a camera-joint median is taken over; fewer: the camera's pooled median


def joint_groups(batch: tuple[int, ...]) -> tuple[np.ndarray, int]:
    """``(N,)`` the joint (last batch axis) of each flattened point, and the number of joints; points without a
    joint axis (a batch of 0 or 1 dimensions) are all one group."""
    groups = group_count(batch)
    return np.arange(int(np.prod(batch, dtype=int))) % groups, groups


def group_count(batch: tuple[int, ...]) -> int:
    """The number of joint groups of :func:`joint_groups` (the last axis of a batch of 2 or more axes, else 1)."""
    return max(batch[-1] if len(batch) >= 2 else 1, 1)


def _median(a: np.ndarray) -> np.ndarray:
    """The median over the last axis of finite ``a`` (``np.median``'s value, bit for bit: the middle element,
    or the mean of the two middle ones), by one partition: ``np.median``'s general path costs 5x more."""
    m = a.shape[-1]
    h = m // 2
    part = np.partition(a, h, axis=-1)
    upper = part[..., h]
    return upper if m % 2 else (part[..., :h].max(axis=-1) + upper) / 2


def _medians(rows: np.ndarray, n_groups: int) -> np.ndarray:
    """``(C, G)`` median finite error per camera and group of ``rows (C, N)`` (NaN: unobserved; the group of
    point ``i`` is ``i % G``, :func:`joint_groups`), falling back to the camera's own median where a group has
    fewer than ``_MIN_SAMPLES`` errors, and to everything pooled where the camera has fewer; NaN where even that
    has too few. Each camera's row is read contiguously, and its groups as the rows of ``(G, N / G)``."""
    c, n = rows.shape
    out = np.full((c, n_groups), np.nan)
    finite = np.isfinite(rows)
    counts = finite.sum(1)

    def pooled():                              # only where a camera has too few errors of its own
        return _median(rows[finite]) if counts.sum() >= _MIN_SAMPLES else np.nan

    for k in range(c):
        whole = counts[k] == n
        out[k] = (_median(rows[k] if whole else rows[k][finite[k]]) if counts[k] >= _MIN_SAMPLES else pooled())
        if n_groups == 1 or n // n_groups < _MIN_SAMPLES:   # the one group is the camera's own median
            continue
        table = np.ascontiguousarray(rows[k].reshape(-1, n_groups).T)        # (G, N / G)
        if whole:
            out[k] = _median(table)
            continue
        ok = np.ascontiguousarray(finite[k].reshape(-1, n_groups).T)
        for g in np.flatnonzero(ok.sum(1) >= _MIN_SAMPLES):
            out[k, g] = _median(table[g][ok[g]])
    return out


def noise_gate(cameras: CameraGroup, obs: Observations, M: np.ndarray, X: np.ndarray,
               conf: TriangulateConfig) -> np.ndarray:
    """``(C, G)`` the noise gate (px) per camera and joint, from the errors of the all-camera points ``X (N, 3)``
    (module docstring); ``max_reproj_error_px`` where nothing could be measured."""
    return gate_from_errors(np.where(obs.seen, _errors(cameras, X, obs, M), np.nan), obs.batch, conf)


def gate_from_errors(err: np.ndarray, batch: tuple[int, ...], conf: TriangulateConfig) -> np.ndarray:
    """:func:`noise_gate` from the errors ``err (N, C)`` of the all-camera points (NaN or inf: unobserved)."""
    rows = np.asarray(err, dtype=float).T
    sigma = _medians(np.where(np.isfinite(rows), rows, np.nan), group_count(batch)) / RAYLEIGH_MEDIAN
    gate = np.maximum(conf.gate_sigmas * sigma, conf.min_gate_px)
    return np.where(np.isfinite(gate), gate, conf.max_reproj_error_px)


def measure_gate(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray | None,
                 conf: TriangulateConfig) -> np.ndarray:
    """The noise gate ``(C, G)`` of observations ``xy (C, ..., 2)`` (G: the size of the last batch axis, or 1)."""
    obs = prepare(cameras, xy, score)
    X = solve_normal(camera_terms(cameras, obs).sum(1))
    X[obs.seen.sum(1) < 2] = np.nan
    return noise_gate(cameras, obs, whitening(cameras, obs.u), X, conf)


def _errors(cameras: CameraGroup, X: np.ndarray, obs: Observations, M: np.ndarray) -> np.ndarray:
    """``(n, C)`` pixel errors of points ``X (n, 3)``; inf where unobserved or NaN, so never an inlier."""
    err = np.sqrt(squared_errors(cameras, X, obs.u, M))
    return np.where(obs.seen & np.isfinite(err), err, np.inf)


_PAIR_BLOCK = 65536  # (pair, point) proposals evaluated at once by the camera-pair search


def _best_pair_inliers(cameras, obs, M, terms, gate):
    """``(n, C)`` inliers of the best camera-pair proposal for each point: most inliers, then least error, then
    the first pair (in ``itertools.combinations`` order). All pairs of a block of points are evaluated at once."""
    n, c = obs.w.shape
    pairs = np.array(list(itertools.combinations(range(c), 2))).reshape(-1, 2)
    best = np.zeros((n, c), dtype=bool)
    if not len(pairs):
        return best
    step = max(1, _PAIR_BLOCK // len(pairs))
    for start in range(0, n, step):
        block = slice(start, start + step)
        best[block] = _best_pair_block(cameras, obs.take(np.arange(n)[block]), M[block], terms[block],
                                       gate[block], pairs)
    return best


def _best_pair_block(cameras, obs, M, terms, gate, pairs):
    """:func:`_best_pair_inliers` of one block of ``k`` points, the ``P`` pairs side by side."""
    k, c = obs.w.shape
    i, j = pairs[:, 0], pairs[:, 1]
    both = obs.seen[:, i] & obs.seen[:, j]                                      # (k, P)
    X = solve_normal((terms[:, i] + terms[:, j]).reshape(-1, 9))               # (k P, 3)
    err = _pair_errors(cameras, X.reshape(k, len(pairs), 3), obs, M)          # (k, P, C)
    inlier = (err <= gate[:, None, :]) & both[..., None]                       # (k, P, C)
    count = inlier.sum(-1)
    cost = np.where(inlier, err * err, 0.0).sum(-1)
    top = count.max(1, keepdims=True)
    choice = np.argmin(np.where(count == top, cost, np.inf), axis=1)          # first of the cheapest
    chosen = inlier[np.arange(k), choice]
    chosen[top[:, 0] == 0] = False
    return chosen


def _pair_errors(cameras, X, obs, M):
    """``(k, P, C)`` pixel errors of the proposals ``X (k, P, 3)`` against each point's observations (as
    :func:`_errors`, broadcast over the proposals instead of copying the observations)."""
    k, n_pairs, _ = X.shape
    c = len(cameras)
    p = matmul_rows(X.reshape(-1, 3), cameras.R.transpose(2, 0, 1).reshape(3, 3 * c)).reshape(k, n_pairs, c, 3)
    p += cameras.t
    z = p[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_z = np.where(z > 0, 1.0 / z, np.nan)
        dx = p[..., 0] * inv_z - obs.u[:, None, :, 0]
        dy = p[..., 1] * inv_z - obs.u[:, None, :, 1]
        m = M[:, None]
        err = np.sqrt(m[..., 0] * dx * dx + 2 * m[..., 1] * dx * dy + m[..., 2] * dy * dy)
    return np.where(obs.seen[:, None] & np.isfinite(err), err, np.inf)


def _resolve(cameras, obs, M, terms, inliers, gate):
    """Re-solve the points from ``inliers (n, C)``; returns the points and the inliers of the result."""
    X = solve_normal(np.where(inliers[..., None], terms, 0.0).sum(1))
    return X, _errors(cameras, X, obs, M) <= gate


def triangulate_robust(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray | None = None,
                       conf: TriangulateConfig | None = None, gate: np.ndarray | None = None) -> Triangulation:
    """Triangulate, dropping cameras whose reprojection error exceeds the gate (see the module docstring).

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
    obs, M, X, used = _inliers(cameras, xy, score, conf, gate)
    return finish_points(cameras, X, obs, used, max(conf.min_cameras, 2), conf.gauss_newton_iters, M)


def robust_points(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray | None, conf: TriangulateConfig,
                  gate: np.ndarray | None = None) -> np.ndarray:
    """The points of :func:`triangulate_robust` alone, ``(..., 3)``: no errors or covariances are computed."""
    obs, M, X, used = _inliers(cameras, xy, score, conf, gate)
    weight = np.where(used, obs.w, 0.0)
    X = gauss_newton_points(cameras, X, obs, M, weight, conf.gauss_newton_iters)
    X[(used.sum(1) < max(conf.min_cameras, 2)) | ~np.isfinite(X).all(-1)] = np.nan
    return X.reshape(obs.batch + (3,))


def _inliers(cameras, xy, score, conf, gate):
    """Prepared observations, their metric, and the robust points ``(N, 3)`` with their inliers ``(N, C)``."""
    obs = prepare(cameras, xy, score)
    M = whitening(cameras, obs.u)
    terms = camera_terms(cameras, obs)                             # (N, C, 9)
    n_seen = obs.seen.sum(1)
    X = solve_normal(terms.sum(1))
    X[n_seen < 2] = np.nan
    if gate is None:
        gate = noise_gate(cameras, obs, M, X, conf) if conf.gate == "noise" else \
            np.full((len(cameras), 1), conf.max_reproj_error_px)
    group, _ = joint_groups(obs.batch)
    limit = np.asarray(gate, dtype=float).T[group % gate.shape[1]]   # (N, C) px
    used = _errors(cameras, X, obs, M) <= limit
    doubtful = np.flatnonzero((used.sum(1) < n_seen) & (n_seen >= 2))
    if doubtful.size:
        sub, sub_M, sub_terms, sub_limit = obs.take(doubtful), M[doubtful], terms[doubtful], limit[doubtful]
        inliers = _best_pair_inliers(cameras, sub, sub_M, sub_terms, sub_limit)
        for _ in range(2):
            X_d, inliers = _resolve(cameras, sub, sub_M, sub_terms, inliers, sub_limit)
        X[doubtful], used[doubtful] = X_d, inliers
    log.debug("robust triangulation: %d of %d points had a camera beyond the gate (median %.1f px); %.1f%% of "
              "observations dropped", doubtful.size, len(X), float(np.median(gate)),
              100 * (1 - used.sum() / max(int(obs.seen.sum()), 1)))
    return obs, M, X, used

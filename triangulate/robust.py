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

This module holds the gate (:func:`gate_from_errors`) and the points-first camera-pair search, vectorised over
points (the only Python loops run over the C (C - 1) / 2 camera pairs), which small batches of doubtful
points take; :func:`triangulate.planar_quality.triangulate_robust` runs the whole in chunks, and
:mod:`triangulate.chunks` has the search in the planar layout.
"""

from __future__ import annotations

import itertools

import numpy as np

from capture.cameras.group import CameraGroup
from triangulate.config import TriangulateConfig
from triangulate.dlt import solve_normal
from triangulate.observations import Observations, project_normalised, squared_errors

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


def gate_from_errors(err: np.ndarray, batch: tuple[int, ...], conf: TriangulateConfig) -> np.ndarray:
    """:func:`noise_gate` from the errors ``err (N, C)`` of the all-camera points (NaN or inf: unobserved)."""
    rows = np.asarray(err, dtype=float).T
    sigma = _medians(np.where(np.isfinite(rows), rows, np.nan), group_count(batch)) / RAYLEIGH_MEDIAN
    gate = np.maximum(conf.gate_sigmas * sigma, conf.min_gate_px)
    return np.where(np.isfinite(gate), gate, conf.max_reproj_error_px)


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
    a, b, _ = (v.reshape(k, n_pairs, -1) for v in project_normalised(cameras, X.reshape(-1, 3)))
    with np.errstate(invalid="ignore"):
        dx, dy = a - obs.u[:, None, :, 0], b - obs.u[:, None, :, 1]
        m = M[:, None]
        err = np.sqrt(m[..., 0] * dx * dx + 2 * m[..., 1] * dx * dy + m[..., 2] * dy * dy)
    return np.where(obs.seen[:, None] & np.isfinite(err), err, np.inf)


def _resolve(cameras, obs, M, terms, inliers, gate):
    """Re-solve the points from ``inliers (n, C)``; returns the points and the inliers of the result."""
    X = solve_normal(np.where(inliers[..., None], terms, 0.0).sum(1))
    return X, _errors(cameras, X, obs, M) <= gate

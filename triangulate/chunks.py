"""The chunk steps of :func:`triangulate.points.triangulate`, on :mod:`triangulate.planar`'s kernels.

A chunk is ``xy (C, n, 2)`` flattening a batch ``(rows, J)``. :func:`robust_chunk` gives the points of
:func:`triangulate.planar_quality.triangulate_robust` but for those whose all-camera fit has a camera beyond the
gate ("doubtful"): those are collected over all chunks and settled together at the end (:func:`settle`) with the same
camera-pair search (most inliers, then least squared error, then the first pair), two re-solves on the inliers
and the Gauss-Newton step, so that its fixed Python cost is paid once per call and not once per chunk.
:func:`settle_inliers` (the search and the re-solves) serves ``triangulate_robust`` too.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from capture.cameras.group import CameraGroup
from triangulate import kernels
from triangulate.dlt import camera_terms
from triangulate.observations import Observations
from triangulate.planar import Planar, dlt_terms, gauss_newton_step, prepare_planar, residuals, scratch, solve_rows
from triangulate.robust import _best_pair_inliers, _resolve, gate_from_errors, joint_groups

CHUNK = 8192  # points solved at once: the (C, 8192) rows of triangulate.planar stay in the L2 cache


def dlt_chunk(cameras: CameraGroup, obs: Planar, min_cameras: int) -> np.ndarray:
    """``(3, n)`` weighted DLT points; NaN with fewer than ``max(min_cameras, 2)`` cameras
    (:func:`triangulate.dlt.dlt_points`)."""
    X = solve_rows(dlt_terms(cameras, obs))
    X[:, obs.seen.sum(0) < max(min_cameras, 2)] = np.nan
    return X


def refine_chunk(cameras: CameraGroup, X: np.ndarray, obs: Planar, res, used: np.ndarray,
                 iterations: int, min_cameras: int) -> np.ndarray:
    """``iterations`` Gauss-Newton steps of ``X (3, n)`` on the ``used (C, n)`` observations, whose residuals
    at ``X`` are ``res`` (None: computed here when needed); NaN where fewer than ``min_cameras`` are used or the
    result is not finite. The C kernel's (:mod:`triangulate.kernels`) where built: ``X`` is then updated in
    place."""
    if kernels.available(cameras):
        return kernels.refine(cameras, X, obs, used, iterations, min_cameras)
    X = gauss_newton(cameras, X, obs, res, used, iterations)[0]
    X[:, (used.sum(0) < min_cameras) | ~np.isfinite(X).all(0)] = np.nan
    return X


def gauss_newton(cameras: CameraGroup, X: np.ndarray, obs: Planar, res, used: np.ndarray, iterations: int):
    """``iterations`` Gauss-Newton steps of ``X (3, n)`` on the ``used (C, n)`` observations (residuals at ``X``:
    ``res``, None: computed if a step needs them): the points and the squared weights ``(C, n)`` they were
    fitted with (scratch arrays)."""
    weight2 = np.multiply(obs.w, used, out=scratch("weight2", used.shape))
    weight2 *= weight2
    for step in range(iterations):
        if step or res is None:
            res = residuals(cameras, X, obs.x, obs.y, obs.M)
        X = gauss_newton_step(cameras, X, obs, res, weight2, f"_gn{step % 2}")
    return X, weight2


@dataclass(frozen=True, eq=False)
class Doubtful:
    """Doubtful points (see the module docstring): their indices ``idx (k,)`` in the call's flat batch, their
    observations (copies) and their gate ``limit (C, k)``, px."""

    idx: np.ndarray
    obs: Planar
    limit: np.ndarray

    @staticmethod
    def of(obs: Planar, idx: np.ndarray, limit: np.ndarray, offset: int = 0) -> "Doubtful":
        """The points ``idx`` of a chunk whose first point is ``offset`` in the call's flat batch."""
        return Doubtful(idx + offset, obs.take(idx), limit[:, idx])

    @staticmethod
    def concat(parts: list["Doubtful"]) -> "Doubtful":
        if len(parts) == 1:
            return parts[0]

        def cat(get):
            return np.concatenate([get(p) for p in parts], axis=-1)

        obs = Planar(*(cat(lambda p, k=k: getattr(p.obs, k)) for k in ("x", "y", "w", "M", "seen")))
        return Doubtful(cat(lambda p: p.idx), obs, cat(lambda p: p.limit))


def observe(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray | None, min_cameras: int,
            errors: bool = True):
    """``xy (C, n, 2)``, ``score (C, n)`` -> the observations, their all-camera DLT points ``(3, n)`` (NaN below
    ``max(min_cameras, 2)`` cameras), their residuals (None from the C kernel, which needs none) and pixel
    errors ``(C, n)``: :func:`prepare_planar` and :func:`linear_points`, in C where built. Without ``errors``
    the numpy kernels leave out the residuals and errors (None)."""
    if kernels.available(cameras):
        obs, X, err = kernels.linear(cameras, xy, score, max(min_cameras, 2))
        return obs, X, None, err
    obs = prepare_planar(cameras, xy, score)
    if not errors:
        return obs, dlt_chunk(cameras, obs, min_cameras), None, None
    return (obs, *linear_points(cameras, obs, min_cameras))


def observations(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray | None) -> Planar:
    """:func:`prepare_planar` of ``xy (C, n, 2)``, ``score (C, n)``; by the C kernel where built."""
    if kernels.available(cameras):
        return kernels.linear(cameras, xy, score, 2)[0]
    return prepare_planar(cameras, xy, score)


def linear_points(cameras: CameraGroup, obs: Planar, min_cameras: int):
    """The all-camera DLT points ``(3, n)`` of ``obs`` (NaN below ``max(min_cameras, 2)`` cameras), their
    residuals and pixel errors ``(C, n)`` (NaN where not finite)."""
    X = dlt_chunk(cameras, obs, min_cameras)
    res = residuals(cameras, X, obs.x, obs.y, obs.M)
    with np.errstate(invalid="ignore"):
        err = np.sqrt(res.err2, out=scratch("err", res.err2.shape))
    return X, res, err


def coded(err: np.ndarray, seen: np.ndarray) -> np.ndarray:
    """Errors ``(C, n)`` as the noise gate reads them: NaN unobserved, inf observed without a finite error."""
    return np.where(seen, np.where(np.isfinite(err), err, np.inf), np.nan)


def gate_limit(gate: np.ndarray, joint: np.ndarray) -> np.ndarray:
    """``(C, k)`` px: the gate ``(C, G)`` of points whose joints (the last batch axis) are ``joint (k,)``; one
    column serves all (a broadcast view)."""
    if gate.shape[1] == 1:
        return np.broadcast_to(gate, (gate.shape[0], len(joint)))
    return gate[:, joint % gate.shape[1]]


def measure_gate(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray | None, conf,
                 batch: tuple[int, ...]) -> np.ndarray:
    """:func:`triangulate.planar_quality.measure_gate` of ``xy (C, n, 2)`` (``n`` flattens ``batch``): ``(C, G)`` px."""
    obs, _, _, err = observe(cameras, xy, score, 2)
    return gate_from_errors(coded(err, obs.seen).T, batch, conf)


def robust_chunk(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray | None, conf, gate: np.ndarray | None,
                 batch: tuple[int, ...], offset: int = 0) -> tuple[np.ndarray, Doubtful]:
    """``(n, 3)`` points of ``xy (C, n, 2)`` (``n`` flattens ``batch``; its first point is ``offset`` in the
    call's flat batch) but for the doubtful ones, whose rows :func:`settle` must replace; ``gate (C, G)`` px,
    None: measured on this chunk (``conf.gate = "noise"``)."""
    obs, X, res, err = observe(cameras, xy, score, 2)
    n_seen = obs.seen.sum(0)
    if gate is None:
        gate = gate_from_errors(coded(err, obs.seen).T, batch, conf) if conf.gate == "noise" else \
            np.full((len(cameras), 1), conf.max_reproj_error_px)
    limit = gate_limit(np.asarray(gate, dtype=float), joint_groups(batch)[0])     # (C, n) px
    used = np.less_equal(err, limit, out=scratch("used", err.shape, bool))   # NaN: False
    used &= obs.seen
    doubtful = Doubtful.of(obs, np.flatnonzero((used.sum(0) < n_seen) & (n_seen >= 2)), limit, offset)
    X = refine_chunk(cameras, X, obs, res, used, conf.gauss_newton_iters, max(conf.min_cameras, 2))
    return X.T, doubtful


def _inliers(cameras: CameraGroup, X: np.ndarray, obs: Planar, limit: np.ndarray):
    """The errors of ``X (3, k)`` and its inliers ``(C, k)``: observed, finite error within ``limit``."""
    with np.errstate(invalid="ignore"):
        err = np.sqrt(residuals(cameras, X, obs.x, obs.y, obs.M).err2)
    return err, (err <= limit) & obs.seen


def _with_weights(obs: Planar, keep: np.ndarray) -> Planar:
    return Planar(obs.x, obs.y, np.where(keep, obs.w, 0.0), obs.M, obs.seen & keep)


def settle(cameras: CameraGroup, d: Doubtful, conf) -> np.ndarray:
    """``(k, 3)`` the doubtful points: the camera-pair search, two re-solves on the inliers, Gauss-Newton on
    them, NaN below ``min_cameras`` (:func:`triangulate.planar_quality.triangulate_robust`'s points);
    in blocks of :data:`CHUNK` points, as the chunks."""
    out = np.empty((len(d.idx), 3))
    for start in range(0, len(d.idx), CHUNK):
        part = slice(start, start + CHUNK)
        obs = d.obs.take(part)
        X, inliers = settle_inliers(cameras, obs, d.limit[:, part])
        out[part] = refine_chunk(cameras, X, obs, None, inliers, conf.gauss_newton_iters,
                                 max(conf.min_cameras, 2)).T
    return out


_FEW = 2048  # fewer doubtful points go through triangulate.robust's points-first search: fewer numpy calls


def settle_inliers(cameras: CameraGroup, obs: Planar, limit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Doubtful points ``obs`` (``k`` points) with their gate ``limit (C, k)`` px -> the points ``(3, k)``
    re-solved from their best camera pair's inliers, twice, and their inliers ``(C, k)`` (module docstring)."""
    if obs.w.shape[1] < _FEW:
        return _inliers_points_first(cameras, obs, limit)
    return _settle_block(cameras, obs, limit)


def _settle_block(cameras: CameraGroup, obs: Planar, limit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`settle_inliers` in the planar layout, one camera pair after the other."""
    c, k = obs.w.shape
    best_count, best_cost, best = np.zeros(k, dtype=int), np.full(k, np.inf), np.zeros((c, k), dtype=bool)
    for i, j in itertools.combinations(range(c), 2):
        pair = np.zeros((c, 1), dtype=bool)
        pair[[i, j]] = True
        both = obs.seen[i] & obs.seen[j]
        if not both.any():
            continue
        err, inlier = _inliers(cameras, solve_rows(dlt_terms(cameras, _with_weights(obs, pair))), obs, limit)
        inlier &= both
        count, cost = inlier.sum(0), np.where(inlier, err * err, 0.0).sum(0)
        better = (count > best_count) | ((count == best_count) & (cost < best_cost) & (count > 0))
        best_count, best_cost = np.where(better, count, best_count), np.where(better, cost, best_cost)
        best[:, better] = inlier[:, better]
    for _ in range(2):
        X = solve_rows(dlt_terms(cameras, _with_weights(obs, best)))
        _, best = _inliers(cameras, X, obs, limit)
    return X.copy(), best


def _inliers_points_first(cameras: CameraGroup, obs: Planar, limit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`settle_inliers` by :mod:`triangulate.robust`'s functions (all camera pairs in one pass), points first."""
    k = obs.w.shape[1]
    pf = Observations(np.stack([obs.x.T, obs.y.T], axis=-1), obs.w.T.copy(), (k,))
    M, limit = np.ascontiguousarray(np.transpose(obs.M, (2, 1, 0))), np.ascontiguousarray(limit.T)
    terms = camera_terms(cameras, pf)
    inliers = _best_pair_inliers(cameras, pf, M, terms, limit)
    for _ in range(2):
        X, inliers = _resolve(cameras, pf, M, terms, inliers, limit)
    return np.ascontiguousarray(X.T), np.ascontiguousarray(inliers.T)

"""The points-first triangulation that ``triangulate_robust`` / ``triangulate_points`` ran before they moved to
the planar layout (triangulate.planar_quality): ``(N, C, k)`` arrays, no chunks. Kept here as the reference
the planar path must agree with to float round-off; the package keeps only the pieces its small-batch search
still uses (triangulate.robust's camera-pair search, triangulate.dlt's terms and solve)."""

from __future__ import annotations

import numpy as np

from triangulate.config import TriangulateConfig
from triangulate.dlt import Triangulation, camera_terms, solve_normal
from triangulate.observations import normal_equations, prepare, squared_errors, to_cameras_first, whitening
from triangulate.robust import _best_pair_inliers, _errors, _resolve, gate_from_errors, joint_groups


def inverse_sym3(H6):
    eye = np.broadcast_to(np.eye(3)[:, None, :], (3,) + H6.shape[:1] + (3,))
    return -np.stack([solve_normal(np.concatenate([H6, eye[k]], axis=-1)) for k in range(3)], axis=-1)


def gauss_newton(cameras, X, obs, M, weight, iterations):
    weight2 = weight * weight
    for step in range(iterations + 1):
        _, H, g = normal_equations(cameras, X, obs.u, M, weight2)
        if step == iterations:
            return X, H
        delta = solve_normal(np.concatenate([H, g], axis=-1))
        X = np.where(np.isfinite(delta), X + delta, X)
    return X, H


def finish_points(cameras, X, obs, used, min_cameras, gauss_newton_iters, M=None):
    M = whitening(cameras, obs.u) if M is None else M
    X, H = gauss_newton(cameras, X, obs, M, np.where(used, obs.w, 0.0), gauss_newton_iters)
    bad = (used.sum(1) < min_cameras) | ~np.isfinite(X).all(-1)
    X[bad] = np.nan
    used = used & ~bad[:, None]
    err = np.sqrt(squared_errors(cameras, X, obs.u, M))
    err[~obs.seen] = np.nan
    cov = inverse_sym3(H)
    cov[bad] = np.nan
    batch = obs.batch
    return Triangulation(X.reshape(batch + (3,)), to_cameras_first(used, batch), to_cameras_first(err, batch),
                         cov.reshape(batch + (3, 3)))


def triangulate_points(cameras, xy, score=None, *, min_cameras, gauss_newton_iters):
    obs = prepare(cameras, xy, score)
    X = solve_normal(camera_terms(cameras, obs).sum(1))
    X[obs.seen.sum(1) < max(min_cameras, 2)] = np.nan
    return finish_points(cameras, X, obs, obs.seen & np.isfinite(X).all(-1)[:, None], min_cameras, gauss_newton_iters)


def measure_gate(cameras, xy, score, conf):
    obs = prepare(cameras, xy, score)
    X = solve_normal(camera_terms(cameras, obs).sum(1))
    X[obs.seen.sum(1) < 2] = np.nan
    M = whitening(cameras, obs.u)
    return gate_from_errors(np.where(obs.seen, _errors(cameras, X, obs, M), np.nan), obs.batch, conf)


def _inliers(cameras, xy, score, conf, gate):
    obs = prepare(cameras, xy, score)
    M = whitening(cameras, obs.u)
    terms = camera_terms(cameras, obs)
    n_seen = obs.seen.sum(1)
    X = solve_normal(terms.sum(1))
    X[n_seen < 2] = np.nan
    if gate is None:
        gate = gate_from_errors(np.where(obs.seen, _errors(cameras, X, obs, M), np.nan), obs.batch, conf) \
            if conf.gate == "noise" else np.full((len(cameras), 1), conf.max_reproj_error_px)
    group, _ = joint_groups(obs.batch)
    limit = np.asarray(gate, dtype=float).T[group % gate.shape[1]]
    used = _errors(cameras, X, obs, M) <= limit
    doubtful = np.flatnonzero((used.sum(1) < n_seen) & (n_seen >= 2))
    if doubtful.size:
        sub, sub_M, sub_terms, sub_limit = obs.take(doubtful), M[doubtful], terms[doubtful], limit[doubtful]
        inliers = _best_pair_inliers(cameras, sub, sub_M, sub_terms, sub_limit)
        for _ in range(2):
            X_d, inliers = _resolve(cameras, sub, sub_M, sub_terms, inliers, sub_limit)
        X[doubtful], used[doubtful] = X_d, inliers
    return obs, M, X, used


def triangulate_robust(cameras, xy, score=None, conf=None, gate=None):
    conf = TriangulateConfig() if conf is None else conf
    obs, M, X, used = _inliers(cameras, xy, score, conf, gate)
    return finish_points(cameras, X, obs, used, max(conf.min_cameras, 2), conf.gauss_newton_iters, M)


def robust_points(cameras, xy, score, conf, gate=None):
    """The points of :func:`triangulate_robust` alone."""
    return triangulate_robust(cameras, xy, score, conf, gate).xyz

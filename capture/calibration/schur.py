"""Levenberg-Marquardt on the reduced camera system (Schur complement of the board poses).

The rig problem has few cameras (C <= ~20, each ``6`` pose and optionally ``4 + n_dist`` lens parameters)
and many board views (each 6 pose parameters) that never share a residual with each other, so the normal
equations are an arrowhead: eliminating every board's 6 x 6 block leaves a dense system of only
``C (6 + n_lens)`` unknowns, solved exactly. Robust losses enter as iteratively reweighted least squares
(weights ``rho'(|r|^2 / s^2)`` per corner, scipy's loss definitions, :mod:`base.losses`); Jacobian blocks are
forward differences
taken for all cameras (or all boards) at once, since each residual depends on one of each.
"""

from __future__ import annotations

import logging

import numpy as np

from base.losses import irls_weights, rho

log = logging.getLogger(__name__)

_STEP = 1e-7  # forward-difference step, relative to max(1, |x|)


def robust_weights(sq: np.ndarray, loss: str, scale: float) -> np.ndarray:
    """IRLS weights (:func:`base.losses.irls_weights`) for squared residual norms ``sq (M,)``, pixels^2."""
    return irls_weights(np.sqrt(sq), loss, scale)


def robust_cost(sq: np.ndarray, loss: str, scale: float) -> float:
    """``sum rho / 2`` (scipy's cost; :func:`base.losses.rho`) for squared residual norms ``sq (M,)``."""
    return float(0.5 * rho(np.sqrt(sq), loss, scale).sum())


def _jacobians(residual_fn, cams, boards, cam_idx, view_idx):
    """Forward-difference blocks: ``(M, 2, Pc)`` w.r.t. each observation's camera, ``(M, 2, 6)`` its board."""
    r0 = residual_fn(cams, boards)
    jc = np.empty(r0.shape + (cams.shape[1],))
    for k in range(cams.shape[1]):
        h = _STEP * np.maximum(1.0, np.abs(cams[:, k]))
        step = cams.copy()
        step[:, k] += h
        jc[:, :, k] = (residual_fn(step, boards) - r0) / h[cam_idx, None]
    jb = np.empty(r0.shape + (6,))
    for k in range(6):
        h = _STEP * np.maximum(1.0, np.abs(boards[:, k]))
        step = boards.copy()
        step[:, k] += h
        jb[:, :, k] = (residual_fn(cams, step) - r0) / h[view_idx, None]
    return r0, jc, jb


def _normal_equations(r, jc, jb, w, cam_idx, view_idx, n_cam, n_view):
    """Blocks of ``J^T W J`` and ``J^T W r``: U ``(C, Pc, Pc)``, V ``(V, 6, 6)``, Wcb ``(C, V, Pc, 6)``."""
    pc = jc.shape[2]
    jcw, jbw = jc * w[:, None, None], jb * w[:, None, None]
    U = np.zeros((n_cam, pc, pc))
    np.add.at(U, cam_idx, np.einsum("mik,mil->mkl", jcw, jc))
    V = np.zeros((n_view, 6, 6))
    np.add.at(V, view_idx, np.einsum("mik,mil->mkl", jbw, jb))
    W = np.zeros((n_cam, n_view, pc, 6))
    np.add.at(W, (cam_idx, view_idx), np.einsum("mik,mil->mkl", jcw, jb))
    gc = np.zeros((n_cam, pc))
    np.add.at(gc, cam_idx, np.einsum("mik,mi->mk", jcw, r))
    gb = np.zeros((n_view, 6))
    np.add.at(gb, view_idx, np.einsum("mik,mi->mk", jbw, r))
    return U, V, W, gc, gb


def _solve(U, V, W, gc, gb, lam, free):
    """The damped Gauss-Newton step ``(dc (C, Pc), db (V, 6))``; ``free (C, Pc)`` masks fixed parameters."""
    n_cam, pc = gc.shape
    Ud = U + lam * np.einsum("cii->ci", U)[:, :, None] * np.eye(pc) + 1e-12 * np.eye(pc)
    Vd = V + lam * np.einsum("vii->vi", V)[:, :, None] * np.eye(6) + 1e-12 * np.eye(6)
    Vinv = np.linalg.inv(Vd)
    Y = np.einsum("cvpk,vkl->cvpl", W, Vinv)
    S = -np.einsum("cvpk,dvqk->cpdq", Y, W)
    S[np.arange(n_cam), :, np.arange(n_cam), :] += Ud
    rhs = -(gc - np.einsum("cvpk,vk->cp", Y, gb))
    S, rhs = S.reshape(n_cam * pc, n_cam * pc), rhs.reshape(-1)
    mask = free.reshape(-1)
    dc = np.zeros(n_cam * pc)
    dc[mask] = np.linalg.solve(S[np.ix_(mask, mask)], rhs[mask])
    dc = dc.reshape(n_cam, pc)
    db = np.einsum("vkl,vl->vk", Vinv, -gb - np.einsum("cvpk,cp->vk", W, dc))
    return dc, db


def levenberg_marquardt(residual_fn, cams, boards, cam_idx, view_idx, free, *, loss: str, scale: float,
                        max_iterations: int, prior=None, tol=1e-12):
    """Minimise ``sum rho(|r_m|^2)`` (+ a quadratic prior) over camera and board parameters.

    Args:
        residual_fn: ``(cams (C, Pc), boards (V, 6)) -> (M, 2)`` residuals, pixels.
        cams, boards: starting parameters.
        cam_idx, view_idx: ``(M,)`` camera and board of each residual.
        free: ``(C, Pc)`` bool, the camera parameters that may change.
        loss, scale: robust loss name and scale (pixels).
        prior: optional ``(x0 (C, Pc), weight (C, Pc))``: adds ``sum (weight (x - x0))^2 / 2`` to the cost.
        max_iterations: at most this many accepted or rejected steps.
        tol: stop when the relative decrease of the cost falls below this.

    Returns:
        ``(cams, boards, residuals (M, 2), iterations, message)``.
    """
    n_cam, n_view = len(cams), len(boards)
    lam = 1e-3

    def total(c, b, r):
        cost = robust_cost(np.sum(r ** 2, 1), loss, scale)
        if prior is not None:
            cost += 0.5 * float(np.sum((prior[1] * (c - prior[0])) ** 2))
        return cost

    r, jc, jb = _jacobians(residual_fn, cams, boards, cam_idx, view_idx)
    cost = total(cams, boards, r)
    message = "maximum number of iterations reached"
    for it in range(1, max_iterations + 1):
        w = robust_weights(np.sum(r ** 2, 1), loss, scale)
        U, V, W, gc, gb = _normal_equations(r, jc, jb, w, cam_idx, view_idx, n_cam, n_view)
        if prior is not None:
            U += np.einsum("ci,ij->cij", prior[1] ** 2, np.eye(cams.shape[1]))
            gc += prior[1] ** 2 * (cams - prior[0])
        dc, db = _solve(U, V, W, gc, gb, lam, free)
        new_c, new_b = cams + dc, boards + db
        new_r = residual_fn(new_c, new_b)
        new_cost = total(new_c, new_b, new_r) if np.all(np.isfinite(new_r)) else np.inf
        if new_cost < cost:
            decrease = (cost - new_cost) / max(cost, 1e-300)
            cams, boards, cost, lam = new_c, new_b, new_cost, max(lam / 10, 1e-9)
            if decrease < tol:
                message = f"converged (relative decrease {decrease:.1e})"
                break
            r, jc, jb = _jacobians(residual_fn, cams, boards, cam_idx, view_idx)
        else:
            lam *= 10
            if lam > 1e8:
                message = "converged (no step decreases the cost)"
                break
    r = residual_fn(cams, boards)
    return cams, boards, r, it, message

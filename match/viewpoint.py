"""Fitting a weak-perspective viewpoint to clicks for every teaching frame at once (Lowe 1991), batched.

Camera: ``u = s * (R @ (X - c))[:2] + t_c`` with ``c`` the centroid of the frame's fitted joints (rotating about
the model centroid, as Lowe does, decorrelates rotation from translation); the result is converted to act on
uncentred world points, ``t = t_c - s * (R @ c)[:2]``.

Parameters q = (phi_x, phi_y, phi_z, log s, t_x, t_y): incremental rotations about the camera axes (R <- R(phi) R),
log scale and image translation (pixels). Lowe's stabilised Gauss-Newton minimises
``|r|^2 + |W (q - q_prior)|^2`` with ``W = diag(sigma_img / sigma_j)`` and ``q_prior`` the closed-form start
(rotation increments accumulate from 0), damping the prior by Levenberg-Marquardt:
``(J^T J + (1 + lambda) W^T W) h = -(J^T r + W^T W (q - q_prior))``; accept -> lambda / 10, reject -> 10 lambda.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from capture.camera import frozen_array
from capture.errors import ShapeError
from match.residuals import Targets

_DEPTH_FLIP = np.diag([1.0, 1.0, -1.0])


@dataclass(frozen=True)
class FitOptions:
    """Defaults of the viewpoint fit; the only place they live."""

    sigma_img_px: float = 2.0            # expected click error, px: the unit every prior is weighed against
    sigma_rot_rad: float = 0.5           # prior std of the rotation about the closed-form start, rad (~29 deg)
    sigma_log_scale: float = 0.3         # prior std of log(scale) about the start (~ x/÷ 1.35)
    sigma_t_px: float = 50.0             # prior std of the image translation about the start, px
    lambda0: float = 1.0                 # initial LM damping, multiplies the prior W^T W (dimensionless)
    lambda_min: float = 1e-12            # floor of the damping, so that 10 x lambda can always grow again
    lambda_max: float = 1e8              # a frame whose damping exceeds this is stuck: no step lowers its cost
    max_iter: int = 50                   # Gauss-Newton iterations at most (early stop once all frames converged)
    ftol: float = 1e-6                   # converged when an accepted step lowers the cost by less than this fraction
    min_scale_px_per_m: float = 1.0      # a fitted scale below this is implausible, px/m (a body < 2 px tall)
    max_scale_px_per_m: float = 1e5      # a fitted scale above this is implausible, px/m (a body > 100k px tall)
    mirror_start: bool = True            # also fit from the depth-flipped start and keep the lower final cost

    def __post_init__(self):
        for name in ("sigma_img_px", "sigma_rot_rad", "sigma_log_scale", "sigma_t_px", "lambda0", "lambda_min",
                     "lambda_max"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"FitOptions.{name} must be positive and finite, got {value}")
        if not (0 < self.min_scale_px_per_m < self.max_scale_px_per_m):
            raise ValueError("FitOptions: need 0 < min_scale_px_per_m < max_scale_px_per_m, got "
                             f"{self.min_scale_px_per_m}, {self.max_scale_px_per_m}")
        if int(self.max_iter) != self.max_iter or self.max_iter < 0:
            raise ValueError(f"FitOptions.max_iter must be a non-negative integer, got {self.max_iter}")

    @property
    def prior_weights(self) -> np.ndarray:
        """``(6,)`` diagonal of W = sigma_img / sigma_j, in px per parameter unit."""
        sig = [self.sigma_rot_rad] * 3 + [self.sigma_log_scale] + [self.sigma_t_px] * 2
        return self.sigma_img_px / np.array(sig)


@dataclass(frozen=True, eq=False)
class ViewpointFit:
    """Per-frame outcome of :func:`fit_viewpoint` for N frames and P parts.

    Attributes:
        R: ``(N, 3, 3)`` rotations cam_from_world.
        scale_px_per_m: ``(N,)``.
        t_px: ``(N, 2)`` translations acting on uncentred world points, pixels.
        cost: ``(N,)`` final objective ``|r|^2 + |W (q - q_prior)|^2``, px^2.
        mirrored: ``(N,)`` True where the depth-flipped start gave the lower cost.
        part_rms_px: ``(N, P)`` ``e'_k``, RMS pixels.
        e: ``(N,)`` ``e_n = sum_k w_k e'_k``, pixels; +inf for failed frames.
        reasons: ``(N,)`` ``""`` or why the frame failed.
    """

    R: np.ndarray
    scale_px_per_m: np.ndarray
    t_px: np.ndarray
    cost: np.ndarray
    mirrored: np.ndarray
    part_rms_px: np.ndarray
    e: np.ndarray
    reasons: tuple[str, ...]

    @property
    def ok(self) -> np.ndarray:
        """``(N,)`` True where the fit succeeded."""
        return np.array([r == "" for r in self.reasons], dtype=bool)


def rotation_exp(phi: np.ndarray) -> np.ndarray:
    """``(N, 3)`` rotation vectors, rad -> ``(N, 3, 3)`` rotations (Rodrigues)."""
    theta = np.linalg.norm(phi, axis=-1)[:, None, None]
    K = skew(phi)
    small = theta < 1e-8
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta ** 2 / 6, np.sin(safe) / safe)
    b = np.where(small, 0.5 - theta ** 2 / 24, (1 - np.cos(safe)) / safe ** 2)
    return np.eye(3) + a * K + b * (K @ K)


def skew(v: np.ndarray) -> np.ndarray:
    """``(..., 3)`` -> ``(..., 3, 3)`` cross-product matrices, ``skew(v) @ w = v x w``."""
    z = np.zeros_like(v[..., 0])
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([np.stack([z, -w, y], -1), np.stack([w, z, -x], -1), np.stack([-y, x, z], -1)], -2)


def closed_form_start(xyz_c: np.ndarray, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closed-form weak-perspective start: affine fit, then the nearest scaled orthonormal rows.

    Args:
        xyz_c: ``(N, K, 3)`` model points, each frame centred on its centroid, metres.
        xy: ``(K, 2)`` clicked points, pixels.

    Returns:
        ``R (N, 3, 3)`` (third row = row1 x row2), ``scale (N,)`` px/m (mean singular value of the affine map;
        0 for degenerate model points) and ``t_c (N, 2)`` pixels (the clicks' centroid) for centred points.
    """
    yc = xy - xy.mean(0)
    gram = np.einsum("nki,nkj->nij", xyz_c, xyz_c)
    # rcond cuts exactly planar (or collinear) model points instead of amplifying round-off along their normal.
    M = np.einsum("nij,nkj,kc->nci", np.linalg.pinv(gram, rcond=1e-10), xyz_c, yc)     # (N, 2, 3)
    U, S, Vt = np.linalg.svd(M, full_matrices=False)
    rows = U @ Vt                                                                        # (N, 2, 3)
    R = np.concatenate([rows, np.cross(rows[:, 0], rows[:, 1])[:, None]], axis=1)
    return R, S.mean(-1), np.broadcast_to(xy.mean(0), (len(R), 2)).copy()


def plane_normal(xyz_c: np.ndarray) -> np.ndarray:
    """``(N, K, 3)`` centred points -> ``(N, 3)`` unit normals of their best-fit planes."""
    _, vecs = np.linalg.eigh(np.einsum("nki,nkj->nij", xyz_c, xyz_c))
    return vecs[:, :, 0]


def mirror_rotation(R: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """The depth-flipped twin ``diag(1, 1, -1) @ R @ (I - 2 n n^T)`` of ``R (N, 3, 3)`` for normals ``(N, 3)``.

    A proper rotation that projects points on the plane (through the centroid, normal n) exactly like R.
    """
    house = np.eye(3) - 2 * np.einsum("ni,nj->nij", normal, normal)
    return _DEPTH_FLIP @ R @ house


def project_centred(xyz_c: np.ndarray, R: np.ndarray, log_s: np.ndarray, t_c: np.ndarray, jacobian: bool = False):
    """``u = exp(log_s) * (R @ X)[:2] + t_c`` for N frames and, optionally, ``du/dq`` at phi = 0.

    Args:
        xyz_c: ``(N, K, 3)`` centred model points, metres.
        R: ``(N, 3, 3)``; log_s: ``(N,)``; t_c: ``(N, 2)`` pixels.

    Returns:
        ``u (N, K, 2)`` pixels, or ``(u, du)`` with ``du (N, K, 2, 6)``: ``d(R(phi) R X)/dphi = -[R X]x``,
        ``du/dlog_s = s (R X)[:2]``, ``du/dt = I``.
    """
    P = xyz_c @ R.transpose(0, 2, 1)
    s = np.exp(log_s)[:, None, None]
    u = s * P[..., :2] + t_c[:, None]
    if not jacobian:
        return u
    dP = -skew(P)[..., :2, :]                                            # (N, K, 2, 3)
    du = np.zeros(u.shape + (6,))
    du[..., :3] = s[..., None] * dP
    du[..., 3] = s * P[..., :2]
    du[..., 0, 4] = 1.0
    du[..., 1, 5] = 1.0
    return u, du


def _objective(xyz_c, targets, R, log_s, t_c, dq, w2) -> np.ndarray:
    """``(N,)`` ``|r|^2 + |W dq|^2``, px^2; NaN -> inf."""
    r = targets.residuals(project_centred(xyz_c, R, log_s, t_c))
    cost = (r ** 2).sum(-1) + (w2 * dq ** 2).sum(-1)
    return np.where(np.isfinite(cost), cost, np.inf)


def lowe_fit(xyz_c, targets: Targets, R, log_s, t_c, options: FitOptions):
    """Lowe's stabilised Gauss-Newton from the given start, all N frames at once.

    Args:
        xyz_c: ``(N, K, 3)`` centred model points, metres, in ``targets.joint_names`` order.
        R, log_s, t_c: ``(N, 3, 3)``, ``(N,)``, ``(N, 2)`` the start (also the prior's mean).

    Returns:
        ``(R, log_s, t_c, cost)`` after the fit, same shapes; ``cost (N,)`` px^2, inf where non-finite.
    """
    R, log_s, t_c = R.copy(), log_s.copy(), t_c.copy()
    n, w2 = len(R), options.prior_weights ** 2
    dq, lam = np.zeros((n, 6)), np.full(n, float(options.lambda0))
    cost = _objective(xyz_c, targets, R, log_s, t_c, dq, w2)
    done = ~np.isfinite(cost)
    for _ in range(int(options.max_iter)):
        idx = np.flatnonzero(~done)
        if idx.size == 0:
            break
        u, du = project_centred(xyz_c[idx], R[idx], log_s[idx], t_c[idx], jacobian=True)
        r, J = targets.residuals(u, du)
        Jt = J.transpose(0, 2, 1)
        A = Jt @ J + (1 + lam[idx])[:, None, None] * np.diag(w2)
        g = (Jt @ r[..., None])[..., 0] + w2 * dq[idx]
        h = -np.linalg.solve(A, g[..., None])[..., 0]
        R_new = rotation_exp(h[:, :3]) @ R[idx]
        ls_new, t_new, dq_new = log_s[idx] + h[:, 3], t_c[idx] + h[:, 4:], dq[idx] + h
        c_new = _objective(xyz_c[idx], targets, R_new, ls_new, t_new, dq_new, w2)
        acc = c_new < cost[idx]
        small = acc & (cost[idx] - c_new <= options.ftol * cost[idx])
        a = idx[acc]
        R[a], log_s[a], t_c[a], dq[a], cost[a] = R_new[acc], ls_new[acc], t_new[acc], dq_new[acc], c_new[acc]
        lam[idx] = np.where(acc, np.maximum(lam[idx] / 10, options.lambda_min), lam[idx] * 10)
        done[idx] = small | (lam[idx] > options.lambda_max)
    return R, log_s, t_c, cost


def fit_viewpoint(xyz: np.ndarray, targets: Targets, options: FitOptions = FitOptions()) -> ViewpointFit:
    """Fit a weak-perspective camera to ``targets`` for each of N model frames, from the closed-form start and
    (``options.mirror_start``) its depth-flipped mirror, keeping the lower final cost per frame.

    Args:
        xyz: ``(N, K, 3)`` model joints in ``targets.joint_names`` order, metres, uncentred (teaching coordinates).
        targets: from :func:`match.residuals.build_targets`.
        options: priors, damping, iteration count and plausible scale bounds.

    Returns:
        A :class:`ViewpointFit`. Frames with NaN joints, degenerate points, a non-finite cost or a scale outside
        ``[min_scale_px_per_m, max_scale_px_per_m]`` are failed: a reason, and ``e = +inf``.
    """
    xyz = np.asarray(xyz, dtype=float)
    if xyz.ndim != 3 or xyz.shape[1:] != (len(targets.joint_names), 3):
        raise ShapeError("xyz", f"(N, {len(targets.joint_names)}, 3)", xyz.shape)
    missing = ~np.isfinite(xyz).all(axis=(1, 2))
    xyz = np.where(missing[:, None, None], 0.0, xyz)            # reported failed below; keeps arithmetic finite
    centroid = xyz.mean(axis=1)
    xyz_c = xyz - centroid[:, None]
    with np.errstate(all="ignore"):
        R, log_s, t_c, cost, mirrored, degenerate = _fit_from_both_starts(xyz_c, targets, options)
        scale = np.exp(log_s)
        rms = targets.part_rms(project_centred(xyz_c, R, log_s, t_c))
        e = (rms * targets.part_weight).sum(-1)
    reasons = _reasons(missing, degenerate, cost, e, scale, options)
    e = np.where([r == "" for r in reasons], e, np.inf)
    t = t_c - scale[:, None] * np.einsum("nij,nj->ni", R, centroid)[:, :2]
    return ViewpointFit(frozen_array(R, "R", (None, 3, 3)), frozen_array(scale, "scale", (None,)),
                        frozen_array(t, "t_px", (None, 2)), frozen_array(cost, "cost", (None,)),
                        frozen_array(mirrored, "mirrored", (None,), bool), frozen_array(rms, "rms", (None, None)),
                        frozen_array(e, "e", (None,)), reasons)


def _fit_from_both_starts(xyz_c, targets: Targets, options: FitOptions):
    """Lowe fits of ``(N, K, 3)`` centred points from the closed-form start and its mirror, stacked as one batch
    of 2N; per frame the lower final cost wins (ties keep the plain start).

    Returns ``(R (N, 3, 3), log_s (N,), t_c (N, 2), cost (N,), mirrored (N,), degenerate (N,))``.
    """
    n = len(xyz_c)
    R, s0, t_c = closed_form_start(xyz_c, targets.xy)
    degenerate = ~(np.isfinite(s0) & (s0 > 0) & np.isfinite(R).all(axis=(1, 2)))
    R[degenerate], s0[degenerate] = np.eye(3), 1.0              # reported failed; keeps arithmetic finite
    starts = [R] + ([mirror_rotation(R, plane_normal(xyz_c))] if options.mirror_start else [])
    k = len(starts)
    fit = lowe_fit(np.concatenate([xyz_c] * k), targets, np.concatenate(starts), np.tile(np.log(s0), k),
                   np.concatenate([t_c] * k), options)
    R, log_s, t_c, cost = (a.reshape((k, n) + a.shape[1:]) for a in fit)
    best, rows = np.argmin(cost, axis=0), np.arange(n)
    return R[best, rows], log_s[best, rows], t_c[best, rows], cost[best, rows], best == 1, degenerate


def _reasons(missing, degenerate, cost, e, scale, options: FitOptions) -> tuple[str, ...]:
    """``(N,)`` failure reasons, most basic first; ``""`` for a good fit."""
    lo, hi = options.min_scale_px_per_m, options.max_scale_px_per_m
    finite = np.isfinite(cost) & np.isfinite(e) & np.isfinite(scale)
    scale_msg = np.char.mod(f"implausible scale %.3g px/m outside [{lo:g}, {hi:g}]", scale)
    out = np.select([missing, degenerate, ~finite, ~((scale >= lo) & (scale <= hi))],
                    ["missing joint in teaching frame", "degenerate teaching frame: the fitted joints coincide",
                     "non-finite cost", scale_msg], default="")
    return tuple(str(r) for r in out)

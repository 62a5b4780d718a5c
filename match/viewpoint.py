"""Fitting a viewpoint to clicks for every teaching frame at once (Lowe 1991), batched over frames.

Model points are centred on the centroid c of each frame's fitted joints (rotating about the model centroid, as
Lowe does, decorrelates rotation from translation); the camera models are in :mod:`match.perspective`.
Parameters q = (phi_x, phi_y, phi_z, p): incremental rotations about the camera axes (R <- R(phi) R) and the
model's vector p ((log s, t) for weak perspective, plus log f for perspective). Lowe's stabilised Gauss-Newton
minimises ``sum rho(r) + |W (q - q_prior)|^2`` with ``W = diag(sigma_img / sigma_j)`` and ``q_prior`` the
closed-form start (rotation increments accumulate from 0), damping the prior by Levenberg-Marquardt:
``(J^T Omega J + (1 + lambda) W^T W) h = -(J^T Omega r + W^T W (q - q_prior))`` with ``Omega`` the robust loss's
IRLS weights (identity for least squares); accept -> lambda / 10, reject -> 10 lambda.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from base.arrays import frozen_array
from base.errors import ShapeError
from base.losses import irls_weights, rho
from base.poses import rotation_angle_deg, rotation_matrices
from match.cameras import PerspectiveCamera, WeakPerspectiveCamera
from match.config import FitConfig
from match.perspective import depth_ratio, make_project_perspective, project_weak, rotated
from match.residuals import Targets

_DEPTH_FLIP = np.diag([1.0, 1.0, -1.0])
#: Two solutions whose rotations differ by less than this are the same solution (no mirror ambiguity), degrees.
SAME_SOLUTION_DEG = 5.0


@dataclass(frozen=True, eq=False)
class ViewpointFit:
    """Per-frame outcome of :func:`fit_viewpoint` for N frames and P parts.

    Attributes:
        R: ``(N, 3, 3)`` rotations cam_from_world.
        scale_px_per_m: ``(N,)`` pixels per metre at the centroid's depth.
        t_px: ``(N, 2)`` weak perspective: translation acting on uncentred world points, pixels.
        focal_px: ``(N,)`` perspective: focal length, pixels (inf for weak perspective).
        t_m: ``(N, 3)`` perspective: cam_from_world translation, metres (NaN for weak perspective).
        principal_px: ``(2,)`` perspective: the principal point, pixels.
        cost: ``(N,)`` final objective ``sum rho(r) + |W (q - q_prior)|^2``, px^2.
        mirrored: ``(N,)`` True where the depth-flipped start gave the lower cost.
        part_rms_px: ``(N, P)`` ``e'_k``, RMS pixels.
        error_px: ``(N,)`` the confidence-weighted sum of the parts' RMS residuals, ``sum_k w_k e'_k`` (the
            paper's ``e_n``), pixels; +inf for failed frames.
        other_error_px: ``(N,)`` ``error_px`` of the other start's solution (inf without a mirror start or if it
            failed).
        other_angle_deg: ``(N,)`` rotation between the two starts' solutions, degrees.
        reasons: ``(N,)`` ``""`` or why the frame failed.
    """

    R: np.ndarray
    scale_px_per_m: np.ndarray
    t_px: np.ndarray
    focal_px: np.ndarray
    t_m: np.ndarray
    principal_px: np.ndarray
    cost: np.ndarray
    mirrored: np.ndarray
    part_rms_px: np.ndarray
    error_px: np.ndarray
    other_error_px: np.ndarray
    other_angle_deg: np.ndarray
    reasons: tuple[str, ...]

    @property
    def ok(self) -> np.ndarray:
        """``(N,)`` True where the fit succeeded."""
        return np.array([r == "" for r in self.reasons], dtype=bool)

    def camera(self, i: int) -> WeakPerspectiveCamera | PerspectiveCamera:
        """The fitted camera of frame ``i``."""
        if np.isfinite(self.focal_px[i]):
            return PerspectiveCamera(self.R[i], self.t_m[i], self.focal_px[i], self.principal_px)
        return WeakPerspectiveCamera(self.R[i], self.scale_px_per_m[i], self.t_px[i])

    def mirror_ambiguity(self, i: int) -> float:
        """``other_error_px / error_px`` at frame ``i`` when the two starts reached different solutions, else inf."""
        if self.other_angle_deg[i] < SAME_SOLUTION_DEG or not np.isfinite(self.other_error_px[i]):
            return np.inf
        return float(self.other_error_px[i] / self.error_px[i]) if self.error_px[i] > 0 else np.inf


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


def project_centred(xyz_c, R, log_s, t_c, jacobian=False):
    """Weak perspective with separate ``log_s (N,)`` and ``t_c (N, 2)``; see :func:`match.perspective.project_weak`."""
    return project_weak(xyz_c, R, np.concatenate([log_s[:, None], t_c], axis=1), jacobian)


def _objective(project, xyz_c, targets, R, p, dq, w2, options):
    """``((N,) sum rho(r) + |W dq|^2`` px^2, NaN -> inf; ``(N, K, 3)`` the rotated points, for the next step)."""
    P = rotated(xyz_c, R)
    r = targets.residuals(project(xyz_c, R, p, P=P))
    cost = rho(r, options.loss, options.loss_scale_px).sum(-1) + (w2 * dq ** 2).sum(-1)
    return np.where(np.isfinite(cost), cost, np.inf), P


def _normal_equations(targets: Targets, u, du, dq, lam, w2, options: FitConfig, prior):
    """``(A, g)`` of Lowe's damped, prior-stabilised (and IRLS-weighted) normal equations, batched (``prior``:
    ``diag(w2)``, precomputed by the caller)."""
    r, J = targets.residuals(u, du)
    Jt = J.transpose(0, 2, 1)
    if options.loss != "linear":
        omega = irls_weights(r, options.loss, options.loss_scale_px)
        J, r = J * omega[..., None], r * omega
    A = Jt @ J + (1 + lam)[:, None, None] * prior
    g = (Jt @ r[..., None])[..., 0] + w2 * dq
    return A, g


def lowe_fit(xyz_c, targets: Targets, R, p, options: FitConfig, project=project_weak):
    """Lowe's stabilised Gauss-Newton from the given start, all N frames at once.

    Args:
        xyz_c: ``(N, K, 3)`` centred model points, metres, in ``targets.joint_names`` order.
        R, p: ``(N, 3, 3)`` and ``(N, Q - 3)`` the start (also the prior's mean).
        project: the camera model, :func:`match.perspective.project_weak` or a perspective projection.

    Returns:
        ``(R, p, cost)`` after the fit, same shapes; ``cost (N,)`` px^2, inf where non-finite.

    The frames still iterating are kept as compact copies (gathered again only when some converge, and written
    back then), so each step costs no gathers or scatters of the whole batch.
    """
    R, p = R.copy(), p.copy()
    n, w2 = len(R), options.prior_weights ** 2
    prior = np.diag(w2)
    cost, P = _objective(project, xyz_c, targets, R, p, np.zeros((n, len(w2))), w2, options)
    ia = np.flatnonzero(np.isfinite(cost))
    X, Ra, pa, ca, Pa = xyz_c[ia], R[ia], p[ia], cost[ia], P[ia]
    dq, lam = np.zeros((len(ia), len(w2))), np.full(len(ia), float(options.lambda0))
    for _ in range(int(options.max_iter)):
        if ia.size == 0:
            break
        u, du = project(X, Ra, pa, jacobian=True, P=Pa)
        A, g = _normal_equations(targets, u, du, dq, lam, w2, options, prior)
        h = -np.linalg.solve(A, g[..., None])[..., 0]
        R_new, p_new, dq_new = rotation_matrices(h[:, :3]) @ Ra, pa + h[:, 3:], dq + h
        c_new, P_new = _objective(project, X, targets, R_new, p_new, dq_new, w2, options)
        acc = c_new < ca
        small = acc & (ca - c_new <= options.ftol * ca)
        a2 = acc[:, None]
        Ra, Pa, ca = np.where(a2[..., None], R_new, Ra), np.where(a2[..., None], P_new, Pa), np.where(acc, c_new, ca)
        pa, dq = np.where(a2, p_new, pa), np.where(a2, dq_new, dq)
        lam = np.where(acc, np.maximum(lam / 10, options.lambda_min), lam * 10)
        done = small | (lam > options.lambda_max)
        if done.any():
            R[ia[done]], p[ia[done]], cost[ia[done]] = Ra[done], pa[done], ca[done]
            keep = ~done
            ia, X, Ra, Pa, pa, ca = ia[keep], X[keep], Ra[keep], Pa[keep], pa[keep], ca[keep]
            dq, lam = dq[keep], lam[keep]
    R[ia], p[ia], cost[ia] = Ra, pa, ca
    return R, p, cost


def resolve_camera(options: FitConfig, xy: np.ndarray, image_wh=None, focal_px: float | None = None) -> FitConfig:
    """``options`` with ``camera = "auto"`` decided for one clicked frame; other cameras returned as they are.

    Perspective when the focal length is known (``focal_px``: the prior's mean, std ``sigma_log_focal_given``) or
    when the clicks ``xy (K, 2)`` span at least ``perspective_share`` of the image height or width (a near camera:
    the focal prior is then the image's larger side, a ~53 deg field of view, instead of the telephoto default);
    else weak perspective.
    """
    if options.camera != "auto":
        return options
    if focal_px is not None:
        return options.model_copy(update={"camera": "perspective", "focal_prior_px": float(focal_px),
                                          "sigma_log_focal": options.sigma_log_focal_given})
    if image_wh is not None and len(xy):
        span = np.ptp(np.asarray(xy, float), axis=0) / np.asarray(image_wh, float)
        if span.max() >= options.perspective_share:
            return options.model_copy(update={"camera": "perspective", "focal_prior_px": float(max(image_wh))})
    return options.model_copy(update={"camera": "weak"})


def fit_viewpoint(xyz: np.ndarray, targets: Targets, options: FitConfig | None = None) -> ViewpointFit:
    """Fit a camera to ``targets`` for each of N model frames, from the closed-form start and
    (``options.mirror_start``) its depth-flipped mirror, keeping the lower final cost per frame.

    Args:
        xyz: ``(N, K, 3)`` model joints in ``targets.joint_names`` order, metres, uncentred (teaching coordinates).
        targets: from :func:`match.residuals.build_targets` (perspective needs ``targets.image_wh``).
        options: the ``[match.fit]`` table: camera model, priors, robust loss, damping, iteration count and plausible
            scale bounds (None: its defaults); ``camera = "auto"`` is decided by :func:`resolve_camera` from the
            targets (without a known focal length).

    Returns:
        A :class:`ViewpointFit`. Frames with NaN joints, degenerate points, a non-finite cost, a scale outside
        ``[min_scale_px_per_m, max_scale_px_per_m]`` or (perspective) points behind the camera are failed: a
        reason, and ``error_px = +inf``.
    """
    options = resolve_camera(FitConfig() if options is None else options, targets.xy, targets.image_wh)
    xyz = np.asarray(xyz, dtype=float)
    if xyz.ndim != 3 or xyz.shape[1:] != (len(targets.joint_names), 3):
        raise ShapeError("xyz", f"(N, {len(targets.joint_names)}, 3)", xyz.shape)
    missing = ~np.isfinite(xyz).all(axis=(1, 2))
    xyz = np.where(missing[:, None, None], 0.0, xyz)            # reported failed below; keeps arithmetic finite
    centroid = xyz.mean(axis=1)
    xyz_c = xyz - centroid[:, None]
    principal = _principal_point(targets, options)
    project = project_weak if options.camera == "weak" else make_project_perspective(principal)
    with np.errstate(all="ignore"):
        sol, degenerate = _fit_from_both_starts(xyz_c, targets, options, project)
        R, p, cost, mirrored = sol["R"], sol["p"], sol["cost"], sol["mirrored"]
        rms = targets.part_rms(project(xyz_c, R, p))
        e = (rms * targets.part_weight).sum(-1)
        behind = (depth_ratio(xyz_c, R, p).min(-1) <= 0) if options.camera == "perspective" else np.zeros(len(R), bool)
    scale = np.exp(p[:, 0])
    reasons = _reasons(missing, degenerate, behind, cost, e, scale, options)
    failed = np.array([r != "" for r in reasons], dtype=bool)
    e = np.where(failed, np.inf, e)
    t_px, focal, t_m = _world_translation(R, p, centroid, principal, options)
    arr = frozen_array
    return ViewpointFit(arr(R, "R", (None, 3, 3)), arr(scale, "scale", (None,)), arr(t_px, "t_px", (None, 2)),
                        arr(focal, "focal", (None,)), arr(t_m, "t_m", (None, 3)), arr(principal, "pp", (2,)),
                        arr(cost, "cost", (None,)), arr(mirrored, "mirrored", (None,), bool),
                        arr(rms, "rms", (None, None)), arr(e, "e", (None,)),
                        arr(np.where(failed, np.inf, sol["other_error_px"]), "other_error_px", (None,)),
                        arr(sol["angle"], "angle", (None,)), reasons)


def _principal_point(targets: Targets, options: FitConfig) -> np.ndarray:
    """The image centre (OpenCV convention) for perspective fits; the clicks' centroid without an image size."""
    if targets.image_wh is None:
        return targets.xy.mean(0)
    return (targets.image_wh - 1.0) / 2.0


def _world_translation(R, p, centroid, principal, options: FitConfig):
    """Weak: ``t = t_c - s (R c)_xy`` px; perspective: ``t = T - R c`` with ``T = ((t_c - c_img) / s, f / s)`` m."""
    n = len(R)
    s, Rc = np.exp(p[:, 0]), np.einsum("nij,nj->ni", R, centroid)
    if options.camera == "weak":
        return p[:, 1:3] - s[:, None] * Rc[:, :2], np.full(n, np.inf), np.full((n, 3), np.nan)
    focal = np.exp(p[:, 3])
    T = np.concatenate([(p[:, 1:3] - principal) / s[:, None], (focal / s)[:, None]], axis=1)
    return np.full((n, 2), np.nan), focal, T - Rc


def _start(xyz_c, targets: Targets, options: FitConfig):
    """Closed-form starts ``R (N, 3, 3)``, ``p (N, Q - 3)`` and the ``(N,)`` mask of degenerate frames."""
    R, s0, t_c = closed_form_start(xyz_c, targets.xy)
    degenerate = ~(np.isfinite(s0) & (s0 > 0) & np.isfinite(R).all(axis=(1, 2)))
    R[degenerate], s0[degenerate] = np.eye(3), 1.0              # reported failed; keeps arithmetic finite
    p = np.concatenate([np.log(s0)[:, None], t_c], axis=1)
    if options.camera == "perspective":
        p = np.concatenate([p, np.full((len(p), 1), np.log(options.focal_prior_px))], axis=1)
    return R, p, degenerate


def _fit_from_both_starts(xyz_c, targets: Targets, options: FitConfig, project):
    """Lowe fits of ``(N, K, 3)`` centred points from the closed-form start and its mirror, stacked as one batch
    of 2N; per frame the lower final cost wins (ties keep the plain start).

    Returns ``({"R", "p", "cost", "mirrored", "other_error_px", "angle"}, degenerate (N,))``.
    """
    n = len(xyz_c)
    R, p, degenerate = _start(xyz_c, targets, options)
    starts = [R] + ([mirror_rotation(R, plane_normal(xyz_c))] if options.mirror_start else [])
    k = len(starts)
    fit = lowe_fit(np.concatenate([xyz_c] * k), targets, np.concatenate(starts), np.tile(p, (k, 1)), options,
                   project)
    R, p, cost = (a.reshape((k, n) + a.shape[1:]) for a in fit)
    best, rows = np.argmin(cost, axis=0), np.arange(n)
    out = {"R": R[best, rows], "p": p[best, rows], "cost": cost[best, rows], "mirrored": best == 1,
           "other_error_px": np.full(n, np.inf), "angle": np.zeros(n)}
    if k == 2:
        other = 1 - best
        R_o, p_o = R[other, rows], p[other, rows]
        out["other_error_px"] = (targets.part_rms(project(xyz_c, R_o, p_o)) * targets.part_weight).sum(-1)
        out["angle"] = rotation_angle_deg(out["R"], R_o)
    return out, degenerate


def _reasons(missing, degenerate, behind, cost, e, scale, options: FitConfig) -> tuple[str, ...]:
    """``(N,)`` failure reasons, most basic first; ``""`` for a good fit."""
    lo, hi = options.min_scale_px_per_m, options.max_scale_px_per_m
    finite = np.isfinite(cost) & np.isfinite(e) & np.isfinite(scale)
    failed = np.stack([missing, degenerate, ~finite, behind, ~((scale >= lo) & (scale <= hi))])
    first = np.argmax(failed, axis=0)                                    # the most basic reason of each frame
    fixed = ("missing joint in teaching frame", "degenerate teaching frame: the fitted joints coincide",
             "non-finite cost", "points behind the camera")
    out = [""] * len(scale)                                              # formatted only where a frame failed
    for i in np.flatnonzero(failed.any(0)).tolist():
        k = int(first[i])
        out[i] = fixed[k] if k < len(fixed) else f"implausible scale {scale[i]:.3g} px/m outside [{lo:g}, {hi:g}]"
    return tuple(out)

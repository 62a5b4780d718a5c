"""Temporal and skeletal refinement: one sparse least-squares problem over the whole clip.

Unknowns: every joint of every frame, ``X (F, J, 3)`` metres. Cost, in units of pixel variance:

- reprojection: ``sum rho(|W (pi_c(X) - u)|)`` over the observations kept by triangulation, under the robust
  ``loss`` with scale ``loss_scale_px`` (iteratively reweighted; :mod:`base.losses`), each weighted by its
  confidence;
- smoothness: ``sum |Delta^d X / sigma_d|^2`` over each joint's d-th finite difference along frames
  (d = 1 velocity, 2 acceleration, 3 jerk), ``sigma_d`` in metres per frame^d;
- optional bones: ``sum ((|X_a - X_b| - L_ab) / sigma_bone)^2``, ``L_ab`` re-estimated each iteration as the
  median length over the clip (estimated, never assumed).

Gauss-Newton. Ordered joint-major (joint, frame, xyz), the normal matrix of reprojection + smoothness is
banded with half-bandwidth 3d, so one LAPACK banded Cholesky solves a step in O(F J d^2). Bones couple two
joints of a frame, off that band: then each step is solved by conjugate gradients preconditioned with the
banded part (which holds every term but the bones' cross-joint blocks). Frames without observations are
filled by the smoothness term; the caller limits how long a filled gap may be.
"""

from __future__ import annotations

import logging
import math

import numpy as np
from scipy.linalg import cho_solve_banded, cholesky_banded
from tqdm import tqdm

from base.losses import irls_weights
from capture.cameras.group import CameraGroup
from triangulate.config import TriangulateConfig
from triangulate.observations import Observations, normal_equations

log = logging.getLogger(__name__)

DERIVATIVES = {"velocity": 1, "acceleration": 2, "jerk": 3}
_PRIOR = 1e-6     # px^2 per m^2 pull toward the start: keeps the system definite where nothing is observed
_CG_ITERS, _CG_TOL = 50, 1e-6


def difference_bands(n_frames: int, order: int) -> np.ndarray:
    """``(order + 1, F)``: ``bands[m, f]`` is entry ``(f, f + m)`` of ``D^T D`` for the order-d difference D."""
    coef = np.array([(-1) ** (order - k) * math.comb(order, k) for k in range(order + 1)], dtype=float)
    bands = np.zeros((order + 1, n_frames))
    rows = n_frames - order                                            # rows r of D: X_r .. X_{r+d}
    f = np.arange(n_frames)
    for m in range(order + 1):
        for k in range(order + 1 - m):                                 # D[r, f] = coef[k] with r = f - k
            r = f - k
            bands[m] += np.where((r >= 0) & (r < rows) & (f + m < n_frames), coef[k] * coef[k + m], 0.0)
    return bands


def _apply_bands(bands: np.ndarray, X: np.ndarray) -> np.ndarray:
    """``(D^T D) X`` along axis 1 of ``X (J, F, 3)`` from its bands."""
    out = bands[0][None, :, None] * X
    for m in range(1, len(bands)):
        out[:, :-m] += bands[m][None, :-m, None] * X[:, m:]
        out[:, m:] += bands[m][None, :-m, None] * X[:, :-m]
    return out


def _robust_weights(err2: np.ndarray, loss: str, scale_px: float) -> np.ndarray:
    """IRLS weights of the robust loss for squared pixel errors (see :mod:`base.losses`); 0 for NaN."""
    with np.errstate(invalid="ignore", divide="ignore"):
        w = irls_weights(np.sqrt(err2), loss, scale_px)
    return np.where(np.isfinite(w), w, 0.0)


def _banded(H: np.ndarray, bands: np.ndarray, lam: float, shape) -> np.ndarray:
    """Upper banded storage ``(3d + 1, J F 3)`` of the reprojection blocks ``H (J, F, 6)`` plus smoothness."""
    j, f = shape
    d = len(bands) - 1
    u = 3 * d
    ab = np.zeros((u + 1, j, f, 3))
    for k, e in enumerate((0, 3, 5)):                                  # diagonal entries of the 3x3 blocks
        ab[u, :, :, k] = H[..., e] + lam * bands[0] + _PRIOR
    ab[u - 1, :, :, 1] += H[..., 1]
    ab[u - 1, :, :, 2] += H[..., 4]
    ab[u - 2, :, :, 2] += H[..., 2]
    for m in range(1, d + 1):
        ab[u - 3 * m, :, m:, :] += lam * bands[m][None, :-m, None]
    return ab.reshape(u + 1, -1)


def _bone_terms(X: np.ndarray, bones, sigma: float):
    """Bone residual gradient ``(J, F, 3)``, the ``n n^T / sigma^2`` blocks ``(B, F, 3, 3)`` and lengths ``(B,)``."""
    grad = np.zeros_like(X)
    blocks, lengths = [], []
    for a, b in bones:
        v = X[a] - X[b]
        length = np.linalg.norm(v, axis=-1)
        L = np.median(length[np.isfinite(length)]) if np.isfinite(length).any() else 0.0
        with np.errstate(invalid="ignore", divide="ignore"):
            n = np.nan_to_num(v / length[:, None])
        r = np.nan_to_num(length - L) / sigma
        grad[a] += r[:, None] * n / sigma
        grad[b] -= r[:, None] * n / sigma
        blocks.append(n[:, :, None] * n[:, None, :] / sigma ** 2)
        lengths.append(L)
    return grad, np.array(blocks), np.array(lengths)


def _add_bone_blocks(ab: np.ndarray, blocks: np.ndarray, bones, shape) -> None:
    """Add each bone's ``n n^T`` block to both its joints' diagonal 3x3 blocks of the banded matrix."""
    j, f = shape
    view = ab.reshape(ab.shape[0], j, f, 3)
    u = ab.shape[0] - 1
    for (a, b), blk in zip(bones, blocks):
        for joint in (a, b):
            for k in range(3):
                for m in range(k, 3):
                    view[u + k - m, joint, :, m] += blk[:, k, m]


def _cross_matvec(v: np.ndarray, blocks: np.ndarray, bones) -> np.ndarray:
    """The bones' cross-joint part ``-n n^T`` of the normal matrix times ``v (J, F, 3)``."""
    out = np.zeros_like(v)
    for (a, b), blk in zip(bones, blocks):
        out[a] -= np.einsum("fkl,fl->fk", blk, v[b])
        out[b] -= np.einsum("fkl,fl->fk", blk, v[a])
    return out


def _solve(ab: np.ndarray, rhs: np.ndarray, blocks, bones) -> np.ndarray:
    """Solve ``(banded + bone cross terms) x = rhs``: directly, or by preconditioned conjugate gradients."""
    factor = cholesky_banded(ab, lower=False)
    x = cho_solve_banded((factor, False), rhs.ravel()).reshape(rhs.shape)
    if not bones:
        return x
    def matvec(v):
        return _banded_matvec(ab, v.ravel()).reshape(v.shape) + _cross_matvec(v, blocks, bones)

    r = rhs - matvec(x)
    z = cho_solve_banded((factor, False), r.ravel()).reshape(r.shape)
    p, rz = z.copy(), float(np.vdot(r, z))
    norm0 = np.sqrt(float(np.vdot(rhs, rhs))) or 1.0
    for _ in range(_CG_ITERS):
        if np.sqrt(float(np.vdot(r, r))) < _CG_TOL * norm0:
            break
        q = matvec(p)
        alpha = rz / float(np.vdot(p, q))
        x, r = x + alpha * p, r - alpha * q
        z = cho_solve_banded((factor, False), r.ravel()).reshape(r.shape)
        rz, rz_old = float(np.vdot(r, z)), rz
        p = z + (rz / rz_old) * p
    return x


def _banded_matvec(ab: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Symmetric banded (upper storage) matrix times vector."""
    u = ab.shape[0] - 1
    out = ab[u] * v
    for o in range(1, u + 1):
        row = ab[u - o, o:]                                           # entries (i, i + o)
        out[:-o] += row * v[o:]
        out[o:] += row * v[:-o]
    return out


def refine_clip(cameras: CameraGroup, X0: np.ndarray, obs: Observations, M: np.ndarray, used: np.ndarray,
                conf: TriangulateConfig | None = None, bones: tuple[tuple[int, int], ...] = ()
                ) -> tuple[np.ndarray, np.ndarray]:
    """Refine a whole clip.

    Args:
        cameras: the C cameras.
        X0: ``(F, J, 3)`` start, metres, with every frame filled (e.g. interpolated); NaN joints stay out.
        obs: the observations, flattened as ``N = F J`` points (frame-major).
        M: ``(N, C, 3)`` pixel metric of each observation.
        used: ``(N, C)`` observations to use (e.g. the robust inliers).
        conf: the ``[triangulate]`` table: ``smooth_derivative``, ``smooth_sigma_mm``, ``loss``,
            ``loss_scale_px``, ``bone_sigma_mm``, ``refine_iterations`` (None: its defaults).
        bones: ``(a, b)`` joint index pairs whose length is kept near its median over the clip (none: no bone term).

    Returns:
        The refined ``(F, J, 3)`` points and the final squared pixel errors ``(N, C)``.
    """
    conf = TriangulateConfig() if conf is None else conf
    f, j, _ = X0.shape
    d = DERIVATIVES[conf.smooth_derivative]
    bands = difference_bands(f, d)
    lam = 1.0 / conf.smooth_sigma_m ** 2
    valid = np.isfinite(X0).all(-1)                                   # (F, J)
    start = np.where(valid[..., None], X0, 0.0).transpose(1, 0, 2).copy()   # (J, F, 3)
    X = start.copy()
    base_w2 = np.where(used, obs.w * obs.w, 0.0)
    for it in tqdm(range(conf.refine_iterations), desc="refining clip", unit="it", disable=None, leave=False):
        flat = X.transpose(1, 0, 2).reshape(-1, 3)
        err2, _, _ = normal_equations(cameras, flat, obs.u, M, base_w2)
        robust_w2 = base_w2 * _robust_weights(err2, conf.loss, conf.loss_scale_px)
        _, H, g = normal_equations(cameras, flat, obs.u, M, robust_w2)
        H = H.reshape(f, j, 6).transpose(1, 0, 2)
        grad = g.reshape(f, j, 3).transpose(1, 0, 2) + lam * _apply_bands(bands, X) + _PRIOR * (X - start)
        ab = _banded(H, bands, lam, (j, f))
        blocks = ()
        if bones:
            bone_grad, blocks, lengths = _bone_terms(X, bones, conf.bone_sigma_m)
            grad += bone_grad
            _add_bone_blocks(ab, blocks, bones, (j, f))
        X = X + _solve(ab, -grad, blocks, bones)
        log.debug("refinement iteration %d: |step| max %.3g m", it, float(np.abs(grad).max()))
    X = X.transpose(1, 0, 2)
    err2 = normal_equations(cameras, X.reshape(-1, 3), obs.u, M, base_w2)[0]
    X = np.where(valid.any(0)[None, :, None], X, np.nan)              # a joint never seen stays NaN
    return X, err2


def clip_information(cameras: CameraGroup, X: np.ndarray, obs: Observations, M: np.ndarray, used: np.ndarray,
                     conf: TriangulateConfig, sigma_px: float) -> np.ndarray:
    """The refinement's information matrix at ``X``, for pixel noise ``sigma_px``: reprojection (robust weights
    as in the last iteration) / sigma^2 plus smoothness, joint-major, in upper banded storage ``(3d + 1, J F 3)``.

    Its inverse is the posterior covariance of the refined points (m^2) under the smoothness prior; bone terms
    are left out (they would add information: the uncertainty is then a little high with ``bone_lengths``).

    Args:
        X: ``(F, J, 3)`` refined points, metres; NaN joints (never observed) carry no reprojection term.
        obs, M, used: as for :func:`refine_clip`.
    """
    f, j, _ = X.shape
    flat = np.nan_to_num(X).reshape(-1, 3)
    base_w2 = np.where(used, obs.w * obs.w, 0.0)
    err2, _, _ = normal_equations(cameras, flat, obs.u, M, base_w2)
    _, H, _ = normal_equations(cameras, flat, obs.u, M, base_w2 * _robust_weights(err2, conf.loss, conf.loss_scale_px))
    H = H.reshape(f, j, 6).transpose(1, 0, 2) / sigma_px ** 2
    bands = difference_bands(f, DERIVATIVES[conf.smooth_derivative])
    return _banded(H, bands, 1.0 / conf.smooth_sigma_m ** 2, (j, f))

"""The cascade's first stages: a cheap, exact, vectorised camera fit of every teaching row, whose best rows (and
their neighbours) are the only ones the full fit (:func:`match.viewpoint.fit_viewpoint`) then fits.

Two closed-form stages, both over all rows at once (numpy, no per-row Python):

1. **affine** (only when the library has more than ``[match.index] prefilter`` rows): the least-squares affine
   camera ``u = M X + t`` (8 DOF) of the clicked joints, solved in closed form from each row's 3 x 3 moment
   matrix; its residual is a lower bound of any weak-perspective fit's, so it only discards rows that no camera
   could fit well. Its ``prefilter`` best rows (per label reading) go on.
2. **robust weak perspective**: iteratively reweighted (the fit's own robust loss, ``[match.fit] loss``) scaled
   orthographic fits from the affine camera's nearest rotation (its polar, in closed form): per reweighting the
   weighted moments of the centred joints ``G`` (3 x 3) and with the centred clicks ``B`` (3 x 2), then
   Levenberg-Marquardt steps in the rotation with the optimal scale ``s = tr(R2 B) / tr(R2 G R2^T)`` (variable
   projection). The Jacobian's products are quadratic in the rotated joints, so every step is built from
   ``R G R^T`` and ``R B`` alone: no per-joint work inside the steps. For a perspective fit (``camera`` resolved
   to perspective) each reweighting first moves the clicks to the weak-perspective plane by the current depth
   ratios ``D = 1 + s (r3 . X) / f`` (POSIT, DeMenthon & Davis 1995), with ``f`` the focal prior. Its score is
   ``sqrt(sum rho(r))``, px: the full fit's ``rss`` without the prior (they agree to ~0.05 px where both
   converge). The depth-flipped start of the full fit changed no rank in the benchmark here, so it is left out.

Per clicked frame the ``[match.index] candidates`` best (row, reading) pairs by the 3-tap mean of these scores
(swapped readings plus ``swap_penalty_px``) are proposed. The recall of the proposal (the exact search's choice is
among it) is measured by ``benchmarks/match_accuracy.py`` (docs/matching.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from base.errors import InputError
from base.joints import LIMB_JOINTS, mirror_name
from base.losses import irls_weights, rho
from teaching.library import Library

#: Reweightings and Levenberg-Marquardt steps per reweighting of the robust stage (3 and 4 majorise-minimise
#: rotation steps instead left rows 10 px above their optimum; these agree with the full fit to ~0.05 px).
REWEIGHTINGS = 2
GN_STEPS = 3
_CHUNK = 1 << 13                # rows per vectorised block: keeps the (3, K, rows) temporaries in cache (~2 MB)


def _polar(m):
    """Rows ``m = (a1, a2, a3, b1, b2, b3)`` of ``(..., 2, 3)`` matrices, each entry an array -> the nearest matrices
    with orthonormal rows, ``(M M^T)^(-1/2) M``, in closed form (``sqrt(A) = (A + sqrt(det A) I) / sqrt(tr A + 2
    sqrt(det A))`` for a 2 x 2 ``A``)."""
    a1, a2, a3, b1, b2, b3 = m
    p, q, r = a1 * a1 + a2 * a2 + a3 * a3, a1 * b1 + a2 * b2 + a3 * b3, b1 * b1 + b2 * b2 + b3 * b3
    sd = np.sqrt(np.maximum(p * r - q * q, 0.0))
    st = np.sqrt(np.maximum(p + r + 2 * sd, 1e-300))
    x, y, z = (p + sd) / st, q / st, (r + sd) / st                   # sqrt(A) = [[x, y], [y, z]]
    det = x * z - y * y
    det = np.where(np.abs(det) > 1e-300, det, 1e-300)
    ix, iy, iz = z / det, -y / det, x / det
    return (ix * a1 + iy * b1, ix * a2 + iy * b2, ix * a3 + iy * b3,
            iy * a1 + iz * b1, iy * a2 + iz * b2, iy * a3 + iz * b3)


def _sym_inverse(g):
    """The 6 entries ``(xx, yy, zz, xy, xz, yz)`` of symmetric 3 x 3 matrices -> those of their inverses."""
    xx, yy, zz, xy, xz, yz = g
    c_xx, c_yy, c_zz = yy * zz - yz * yz, xx * zz - xz * xz, xx * yy - xy * xy
    c_xy, c_xz, c_yz = xz * yz - xy * zz, xy * yz - xz * yy, xy * xz - xx * yz
    det = xx * c_xx + xy * c_xy + xz * c_xz
    det = np.where(np.abs(det) > 1e-300, det, np.nan)
    return tuple(c / det for c in (c_xx, c_yy, c_zz, c_xy, c_xz, c_yz))


def _sym_apply(g, v):
    """Symmetric ``g`` (6 entries) times 3-vectors ``v`` (3 arrays)."""
    xx, yy, zz, xy, xz, yz = g
    return (xx * v[0] + xy * v[1] + xz * v[2], xy * v[0] + yy * v[1] + yz * v[2], xz * v[0] + yz * v[1] + zz * v[2])


def _moments(P, u, w):
    """Weighted centred moments of joints ``P (3, K, N)`` and clicks ``u (2, K, N)`` (or ``(2, K, 1)``) with
    weights ``w (K, N)`` (None: 1) -> ``(Pc, uc, G (6 entries, each (N,)), B (B[i][c], each (N,)))``."""
    if w is None:
        Pc, uc, wP = P - P.mean(1, keepdims=True), u - u.mean(1, keepdims=True), None
    else:
        sw = w.sum(0)
        Pc = P - (P * w).sum(1, keepdims=True) / sw
        uc = u - (u * w).sum(1, keepdims=True) / sw
    wP = Pc if w is None else Pc * w
    X, Y, Z = Pc
    g = ((wP[0] * X).sum(0), (wP[1] * Y).sum(0), (wP[2] * Z).sum(0), (wP[0] * Y).sum(0), (wP[0] * Z).sum(0),
         (wP[1] * Z).sum(0))
    if uc.shape[-1] == 1:                                          # shared clicks: vector-matrix products
        b = [[uc[c, :, 0] @ wP[i] for c in range(2)] for i in range(3)]
    else:
        b = [[(wP[i] * uc[c]).sum(0) for c in range(2)] for i in range(3)]
    return Pc, uc, g, b


def _affine_rows(g, b):
    """The affine camera's rows ``M = B^T G^-1`` as 6 entries (row u then row v)."""
    gi = _sym_inverse(g)
    mu = _sym_apply(gi, (b[0][0], b[1][0], b[2][0]))
    mv = _sym_apply(gi, (b[0][1], b[1][1], b[2][1]))
    return mu + mv


def affine_scores(P: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """``P (3, K, N)`` model joints (``targets.joint_names`` order), ``xy (K, 2)`` clicks -> ``(N,)`` root of the
    least-squares affine fit's residual sum of squares, px (inf for degenerate rows).

    (One robust reweighting of it changed no worst-case rank in the benchmark, at 2.5x the cost.)"""
    with np.errstate(all="ignore"):
        _, uc, g, b = _moments(P, xy.T[:, :, None], None)
        m = _affine_rows(g, b)
        rss = (uc ** 2).sum() - sum(m[i] * b[i][0] + m[3 + i] * b[i][1] for i in range(3))
    return np.where(np.isfinite(rss), np.sqrt(np.maximum(rss, 0.0)), np.inf)


def robust_scores(P: np.ndarray, xy: np.ndarray, loss: str, loss_scale_px: float,
                  focal_px: float | None = None, principal_px: np.ndarray | None = None) -> np.ndarray:
    """``P (3, K, N)`` model joints, ``xy (K, 2)`` clicks -> ``(N,)`` ``sqrt(sum rho(r))`` of a reweighted scaled
    orthographic fit (perspective-corrected when ``focal_px`` is given), px; inf for degenerate rows."""
    with np.errstate(all="ignore"):
        out = _robust_block(P, xy, loss, loss_scale_px, focal_px, principal_px)
    return np.where(np.isfinite(out), out, np.inf)


def _robust_block(P, xy, loss, scale, focal, principal):
    n, clicks = P.shape[-1], xy.T[:, :, None]                      # clicks (2, K, 1)
    _, _, g, b = _moments(P, clicks, None)
    m = _polar(_affine_rows(g, b))
    R = np.array((m[:3], m[3:], (m[1] * m[5] - m[2] * m[4], m[2] * m[3] - m[0] * m[5], m[0] * m[4] - m[1] * m[3])))
    u, w, s, lam = clicks, None, None, np.full(n, 0.1)
    for _ in range(REWEIGHTINGS + 1):
        Pc, uc, g, b = _moments(P, u, w)
        uu = ((uc ** 2).sum(0) * (1.0 if w is None else w)).sum(0)
        R, s, lam = _gauss_newton(R, s, lam, g, b, uu)
        r = [uc[c] - s * (R[c][0] * Pc[0] + R[c][1] * Pc[1] + R[c][2] * Pc[2]) for c in range(2)]
        if focal is not None:
            depth = np.maximum(1.0 + s * (R[2][0] * Pc[0] + R[2][1] * Pc[1] + R[2][2] * Pc[2]) / focal, 1e-3)
            r = [rc / depth for rc in r]                                  # image-plane residuals
            u = principal[:, None, None] + (clicks - principal[:, None, None]) * depth    # to the weak plane
        w = irls_weights(np.sqrt((r[0] ** 2 + r[1] ** 2) / 2), loss, scale)
        if focal is not None:
            w = w / depth ** 2
    cost = np.sqrt((rho(r[0], loss, scale) + rho(r[1], loss, scale)).sum(0))
    return cost


def _product(a, b):
    """Batched matrix products of stacked ``a (I, L, N)`` and ``b (L, J, N)`` -> ``(I, J, N)``, each entry summed
    over ``l`` in order, as ``a[i][0] * b[0][j] + a[i][1] * b[1][j] + ...`` written out (bit for bit): two numpy
    calls instead of one per entry."""
    out = a[:, 0, None] * b[None, 0]
    for k in range(1, a.shape[1]):
        out += a[:, k, None] * b[None, k]
    return out


def _rotated(R, G, B):
    """Rotated moments from stacked rotations ``R (3, 3, N)``, moments ``G (3, 3, N)`` and ``B (3, 2, N)``:
    ``Q = R G R^T (3, 3, N)`` and ``C = R B (3, 2, N)``."""
    return _product(R, _product(G, R.transpose(1, 0, 2))), _product(R, B)


def _weighted_cost(s, Q, C, uu):
    """``sum w |uc - s (R X)_xy|^2`` from the rotated moments (:func:`_rotated`)."""
    return uu - 2 * s * (C[0, 0] + C[1, 1]) + s ** 2 * (Q[0, 0] + Q[1, 1])


def _gauss_newton(R, s, lam, g, b, uu):
    """:data:`GN_STEPS` Levenberg-Marquardt steps (damping ``lam (N,)``: / 10 on a kept step, x 10 on a rejected
    one) in the rotation increment of the weighted scaled orthographic fit ``R (3, 3, N)``, the scale ``s`` optimal
    for each rotation (variable projection), all from the moments ``g``, ``b``: the Jacobian's products are
    quadratic in the rotated joints, so ``Q = R G R^T`` and ``C = R B`` give them. Returns ``(R, s, lam)``."""
    xx, yy, zz, xy, xz, yz = g
    G, B = np.array(((xx, xy, xz), (xy, yy, yz), (xz, yz, zz))), np.array(b)
    Q, C = _rotated(R, G, B)
    s = (C[0, 0] + C[1, 1]) / (Q[0, 0] + Q[1, 1])
    cost = _weighted_cost(s, Q, C, uu)
    for _ in range(GN_STEPS):
        qxx, qyy, qzz, qxz, qyz = Q[0, 0], Q[1, 1], Q[2, 2], Q[0, 2], Q[1, 2]
        s2, plane = s ** 2, qxx + qyy
        d = 1 + lam
        H = (s2 * qzz * d + 1e-9 * s2 * plane, s2 * qzz * d + 1e-9 * s2 * plane, s2 * plane * d, 0 * s,
             -s2 * qxz, -s2 * qyz)
        grad = (-s * (s * qyz - C[2, 1]), -s * (C[2, 0] - s * qxz), -s * (C[0, 1] - C[1, 0]))
        h = [-x for x in _sym_apply(_sym_inverse(H), grad)]
        R_new = _product(_rodrigues(np.array(h)), R)
        Q_new, C_new = _rotated(R_new, G, B)
        s_new = (C_new[0, 0] + C_new[1, 1]) / (Q_new[0, 0] + Q_new[1, 1])
        c_new = _weighted_cost(s_new, Q_new, C_new, uu)
        ok = c_new < cost
        lam = np.clip(np.where(ok, lam / 10, lam * 10), 1e-6, 1e6)
        R, Q, C = np.where(ok, R_new, R), np.where(ok, Q_new, Q), np.where(ok, C_new, C)
        s, cost = np.where(ok, s_new, s), np.fmin(c_new, cost)
    return R, s, lam


def _rodrigues(phi):
    """``(3, N)`` rotation vectors -> ``(3, 3, N)`` rotations ``I + sin(t) [a]x + (1 - cos(t)) [a]x^2``."""
    theta = np.sqrt((phi ** 2).sum(0))
    x, y, z = phi / np.maximum(theta, 1e-300)
    sn, cs = np.sin(theta), 1 - np.cos(theta)
    xy, xz, yz = cs * x * y, cs * x * z, cs * y * z
    return np.array([[1 - cs * (y * y + z * z), xy - sn * z, sn * y + xz],
                     [sn * z + xy, 1 - cs * (x * x + z * z), yz - sn * x],
                     [xz - sn * y, sn * x + yz, 1 - cs * (x * x + y * y)]])


@dataclass(frozen=True, eq=False)
class Shortlist:
    """The limb joints of every teaching row, for the cascade's cheap stages (no cache: building is a copy).

    Attributes:
        joint_names: ``(K,)`` the limb joints the set has (library order of :data:`LIMB_JOINTS`).
        xyz: ``(3, K, N)`` float32 metres, coordinate- and joint-major (NaN rows are never proposed).
        motion_index: ``(N,)`` each row's motion (3-tap means stay within a motion).
        valid: ``(N,)`` rows whose joints are all finite.
        centred: ``(K, 3 N)`` float32 the joints centred on each row's centroid of all K (columns ``i * N + n``), and
            inverse: ``(6, N)`` the inverses of their 3 x 3 moment matrices: the affine stage of clicks on all K
            joints is then one matrix product (:meth:`_affine_all`).
    """

    joint_names: tuple[str, ...]
    xyz: np.ndarray
    motion_index: np.ndarray
    valid: np.ndarray
    centred: np.ndarray
    inverse: np.ndarray

    @classmethod
    def build(cls, library: Library) -> "Shortlist":
        joints = tuple(j for j in LIMB_JOINTS if j in library.joint_names)
        if len(joints) < 3:
            raise InputError(f"teaching set has only {list(joints)} of the limb joints; the cascade needs 3")
        xyz = library.xyz[:, [library.joint_names.index(j) for j in joints]].astype(float)
        valid = np.isfinite(xyz).all(axis=(1, 2))
        xyz = np.ascontiguousarray(np.where(valid[:, None, None], xyz, 0.0).transpose(2, 1, 0))     # (3, K, N)
        Pc, _, g, _ = _moments(xyz, np.zeros((2, len(joints), 1)), None)
        with np.errstate(all="ignore"):
            inverse = np.array(_sym_inverse(g), np.float32)
        centred = np.ascontiguousarray(Pc.transpose(1, 0, 2).reshape(len(joints), -1), np.float32)
        return cls(joints, xyz.astype(np.float32), np.asarray(library.motion_index), valid, centred, inverse)

    @property
    def n_frames(self) -> int:
        return len(self.valid)

    @property
    def nbytes(self) -> int:
        return self.xyz.nbytes + self.centred.nbytes + self.inverse.nbytes

    def _affine_all(self, targets, cols) -> np.ndarray:
        """``(R * N,)`` the affine stage for clicks on every joint (each reading's ``cols`` a permutation of the
        K joints): ``B = Pc^T y_c`` for all rows and readings in one matrix product, then
        ``rss = |y_c|^2 - tr(B^T G^-1 B)``."""
        n, k = self.n_frames, len(self.joint_names)
        yc = targets[0].xy - targets[0].xy.mean(0)
        U = np.zeros((2 * len(cols), k), np.float32)
        for r, c in enumerate(cols):
            U[2 * r:2 * r + 2, c] = yc.T
        B = (U @ self.centred).reshape(-1, 3, n)                 # float32 B[2 r + c, i, n]: a prefilter's precision
        out = []
        with np.errstate(all="ignore"):
            for r in range(len(cols)):
                b = [[B[2 * r + c, i] for c in range(2)] for i in range(3)]
                gb = [_sym_apply(self.inverse, (b[0][c], b[1][c], b[2][c])) for c in range(2)]
                fit = sum(b[i][c] * gb[c][i] for i in range(3) for c in range(2))
                rss = np.float32((yc ** 2).sum()) - fit
                out.append(np.where(np.isfinite(rss), np.sqrt(np.maximum(rss, 0.0)), np.inf))
        return np.concatenate(out)

    def scores(self, targets, fit, pairs: np.ndarray | None = None, stage: str = "robust") -> np.ndarray:
        """``(len(pairs),)`` one stage's score of each (row, reading) pair, px (inf for invalid rows).

        Args:
            targets: the readings (``match.residuals.Targets``): plain, and optionally left/right-swapped.
            fit: the resolved ``[match.fit]`` table (its loss, and for perspective its focal prior).
            pairs: sorted pair numbers ``reading * N + row``; None: every pair.
            stage: ``"affine"`` or ``"robust"``.

        Both readings are one batch: the swapped one scores the plain clicks against the row with left and right
        relabelled (the same pairs of model joint and click).
        """
        n, t = self.n_frames, targets[0]
        names = [[mirror_name(j) if r == 1 else j for j in t.joint_names] for r in range(len(targets))]
        absent = sorted({j for js in names for j in js if j not in self.joint_names})
        if absent:
            raise InputError(f"teaching set has no joints {absent}; it has {list(self.joint_names)}")
        cols = [np.array([self.joint_names.index(j) for j in js]) for js in names]
        if pairs is None and stage == "affine" and all(len(c) == len(self.joint_names) for c in cols):
            return np.where(np.tile(self.valid, len(targets)), self._affine_all(targets, cols), np.inf)
        pairs = np.arange(len(targets) * n) if pairs is None else np.asarray(pairs)
        reading, rows = pairs // n, pairs % n
        principal = t.xy.mean(0) if t.image_wh is None else (t.image_wh - 1.0) / 2.0
        focal = fit.focal_prior_px if fit.camera == "perspective" else None
        out = np.empty(len(pairs))
        for a in range(0, len(pairs), _CHUNK):
            r, i = reading[a:a + _CHUNK], rows[a:a + _CHUNK]
            X = np.empty((3, len(cols[0]), len(i)))                               # float64
            for k, c in enumerate(cols):
                seg = np.flatnonzero(r == k)
                if len(seg):
                    ii = i[seg]
                    X[:, :, seg] = (self.xyz[:, c, ii[0]:ii[-1] + 1] if ii[-1] - ii[0] + 1 == len(ii)
                                    else np.take(self.xyz, ii, axis=2)[:, c])
            out[a:a + _CHUNK] = (affine_scores(X, t.xy) if stage == "affine"
                                 else robust_scores(X, t.xy, fit.loss, fit.loss_scale_px, focal, principal))
        return np.where(self.valid[rows], out, np.inf)

    def ranked(self, targets, conf, fit) -> np.ndarray:
        """``(R, N)`` what :meth:`propose` ranks: per reading (``targets``: ``match.residuals.Targets``) the 3-tap
        mean of the robust stage's scores, plus ``conf.swap_penalty_px`` for the swapped reading, px; inf for the
        pairs the affine stage dropped (above ``conf.index.prefilter`` pairs) and invalid rows. ``fit``: the
        ``[match.fit]`` table resolved for these clicks."""
        n, keep = self.n_frames, conf.index.prefilter
        penalty = np.repeat([conf.swap_penalty_px if r == 1 else 0.0 for r in range(len(targets))], n)
        pairs = np.arange(len(targets) * n)
        if len(pairs) > keep:
            coarse = self.scores(targets, fit, stage="affine") + penalty
            pairs = np.sort(np.argpartition(coarse, keep - 1)[:keep])
        e = np.full(len(targets) * n, np.inf)
        e[pairs] = self.scores(targets, fit, pairs) + penalty[pairs]
        return np.stack([_three_tap(x, self.motion_index) for x in e.reshape(len(targets), n)])

    def propose(self, targets, conf, fit) -> list[np.ndarray]:
        """Per reading, the rows of the ``conf.index.candidates`` best (row, reading) pairs of :meth:`ranked`,
        sorted."""
        n, flat = self.n_frames, self.ranked(targets, conf, fit).ravel()
        k = min(conf.index.candidates, int(np.isfinite(flat).sum()))
        best = np.argpartition(flat, k - 1)[:k] if k else np.zeros(0, int)
        return [np.sort(best[best // n == r] % n) for r in range(len(targets))]


def _three_tap(e: np.ndarray, motion_index: np.ndarray) -> np.ndarray:
    """The mean of the finite scores among rows n-1, n, n+1 of the same motion; inf where ``e`` is."""
    from match.matcher import smooth_scores

    return smooth_scores(e, motion_index, "3tap")

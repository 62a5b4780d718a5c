"""The default triangulation path in a planar layout: every per-observation quantity one contiguous ``(C, n)``.

:func:`triangulate.points.triangulate` runs its chunks through here. The arithmetic is that of
:mod:`triangulate.dlt`, :mod:`triangulate.observations` and :mod:`triangulate.robust` (the same DLT normal
equations, the same first-order pixel metric, gate, camera-pair search and Gauss-Newton step), so the points
agree with theirs to float round-off; what differs is the layout. There each quantity is ``(N, C)`` or
``(N, C, k)``, points first, so every camera's column is a strided view and each step allocates its
temporaries; here ``x``, ``y``, the weights and the metric are ``(C, n)`` rows, the Newton inversion of the
lens runs in place, the per-camera sums of the normal equations are ``(k, kC) @ (kC, n)`` products, the 3x3
solves read nine contiguous rows, and the reprojection of the linear points is computed once and reused by
the gate and by the Gauss-Newton step. Only the few points the gate doubts go through the camera-pair search
of :mod:`triangulate.robust`, points first.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from capture.cameras.distortion import PlanarLenses, undistort_pinhole_planar
from capture.cameras.group import CameraGroup
from triangulate.dlt import _DEGENERATE, _basis
from triangulate.observations import _BLOCK_FLOPS, Observations, _rotation_basis, whitening


def matmul_cols(A: np.ndarray, B: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """``A (M, K) @ B (K, n)`` in blocks of columns small enough for OpenBLAS to stay single-threaded (see
    :data:`triangulate.observations._BLOCK_FLOPS`); the same result."""
    m, k = A.shape
    n = B.shape[1]
    out = np.empty((m, n)) if out is None else out
    cols = max(16, _BLOCK_FLOPS // max(m * k, 1))
    for start in range(0, n, cols):
        np.matmul(A, B[:, start:start + cols], out=out[:, start:start + cols])
    return out


class _Rig:
    """What every chunk needs of the cameras, computed once per camera group (:func:`rig`)."""

    def __init__(self, cameras: CameraGroup):
        c = len(cameras)
        Ki, K, R = cameras._K_inv, cameras.K, cameras.R
        self.Ki = tuple(Ki[:, i, j, None].copy() for i, j in ((0, 0), (0, 1), (0, 2), (1, 0), (1, 1), (1, 2)))
        self.K = tuple(K[:, i, j, None].copy() for i, j in ((0, 0), (0, 1), (1, 0), (1, 1)))
        self.skew = bool(np.any(K[:, 0, 1]) or np.any(K[:, 1, 0]) or np.any(Ki[:, 0, 1]) or np.any(Ki[:, 1, 0]))
        self.fx2, self.fy2 = self.K[0] ** 2, self.K[3] ** 2
        self.lenses = None if cameras.fisheye else PlanarLenses(cameras.dist)
        self.dlt = np.ascontiguousarray(_basis(cameras).reshape(4 * c, 9).T)           # (9, 4C)
        # Gauss-Newton: G's entries 2 and 4 and q's entry 2 enter negated; the signs live in the bases
        sign6, sign3 = np.array([1, 1, -1, 1, -1, 1.0]), np.array([1, 1, -1.0])
        self.hessian = np.ascontiguousarray((_rotation_basis(R) * sign6[:, None]).reshape(6 * c, 6).T)
        self.gradient = np.ascontiguousarray((R * sign3[:, None]).reshape(3 * c, 3).T)  # (3, 3C)
        self.R = np.ascontiguousarray(R.reshape(3 * c, 3))
        self.t = cameras.t[:, :, None].copy()


@functools.lru_cache(maxsize=8)
def rig(cameras: CameraGroup) -> _Rig:
    """The :class:`_Rig` of ``cameras`` (a camera group is immutable, and hashed by identity)."""
    return _Rig(cameras)


@dataclass(frozen=True, eq=False)
class Planar:
    """Observations of ``n`` points by ``C`` cameras, cameras first.

    Attributes:
        x, y: ``(C, n)`` undistorted normalised coordinates; 0 where unusable.
        w: ``(C, n)`` weights >= 0; 0 where missing (NaN, negative or zero score, NaN pixel).
        M: ``(3, C, n)`` pixel metric ``(m00, m01, m11)`` (:func:`triangulate.observations.whitening`).
    """

    x: np.ndarray
    y: np.ndarray
    w: np.ndarray
    M: np.ndarray

    @property
    def seen(self) -> np.ndarray:
        return self.w > 0

    def points_first(self, idx: np.ndarray) -> tuple[Observations, np.ndarray]:
        """The observations and metric ``(k, C, 3)`` of the points ``idx`` in :mod:`triangulate.observations`'
        points-first layout."""
        u = np.stack([self.x[:, idx].T, self.y[:, idx].T], axis=-1)
        M = np.ascontiguousarray(np.transpose(self.M[:, :, idx], (2, 1, 0)))
        return Observations(u, self.w[:, idx].T.copy(), (len(idx),)), M


def prepare_planar(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray | None) -> Planar:
    """``xy (C, n, 2)`` pixels and ``score (C, n)`` (None: ones) -> :class:`Planar`; as
    :func:`triangulate.observations.prepare` then :func:`~triangulate.observations.whitening`."""
    px, py = np.ascontiguousarray(xy[..., 0]), np.ascontiguousarray(xy[..., 1])
    w = np.ones(px.shape) if score is None else np.ascontiguousarray(score, dtype=float)
    if cameras.fisheye:
        u = cameras.undistort(xy)
        x, y = np.ascontiguousarray(u[..., 0]), np.ascontiguousarray(u[..., 1])
    else:
        k = rig(cameras)
        k00, k01, k02, k10, k11, k12 = k.Ki
        x = k00 * px
        if k.skew:
            x += k01 * py
            y = k10 * px
            y += k11 * py
        else:
            y = k11 * py
        x += k02
        y += k12
        x, y = undistort_pinhole_planar(x, y, k.lenses)
    ok = np.isfinite(x)
    ok &= np.isfinite(y)
    ok &= w > 0
    if not ok.all():
        w = np.where(ok, w, 0.0)
        np.copyto(x, 0.0, where=~ok)
        np.copyto(y, 0.0, where=~ok)
    return Planar(x, y, w, _metric(cameras, x, y))


def _metric(cameras: CameraGroup, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``(3, C, n)`` pixel metric at undistorted ``x, y (C, n)``."""
    if cameras.fisheye:
        M = whitening(cameras, np.stack([x.T, y.T], axis=-1))         # (n, C, 3)
        return np.ascontiguousarray(np.transpose(M, (2, 1, 0)))
    k = rig(cameras)
    _, a, b, d, _ = k.lenses.jacobian(x, y)
    M = np.empty((3,) + x.shape)
    if not k.skew:                                    # W = diag(fx, fy) J
        fx2, fy2 = k.fx2, k.fy2
        bb = b * b
        np.multiply(a, a, out=M[0])
        M[0] *= fx2
        M[0] += fy2 * bb
        np.multiply(fx2, a, out=M[1])
        M[1] += fy2 * d
        M[1] *= b
        np.multiply(d, d, out=M[2])
        M[2] *= fy2
        M[2] += fx2 * bb
        return M
    k00, k01, k10, k11 = k.K
    w00 = k00 * a
    w00 += k01 * b
    w01 = k00 * b
    w01 += k01 * d
    w10 = k10 * a
    w10 += k11 * b
    w11 = k10 * b
    w11 += k11 * d
    np.multiply(w00, w00, out=M[0])
    M[0] += w10 * w10
    np.multiply(w00, w01, out=M[1])
    M[1] += w10 * w11
    np.multiply(w01, w01, out=M[2])
    M[2] += w11 * w11
    return M


def dlt_terms(cameras: CameraGroup, obs: Planar) -> np.ndarray:
    """``(9, n)`` normal-equation terms summed over cameras (:func:`triangulate.dlt.summed_terms`)."""
    c, n = obs.w.shape
    coef = np.empty((c, 4, n))
    w2 = obs.w * obs.w
    np.multiply(w2, obs.x, out=coef[:, 1])
    np.multiply(w2, obs.y, out=coef[:, 2])
    np.multiply(coef[:, 1], obs.x, out=coef[:, 0])
    coef[:, 0] += coef[:, 2] * obs.y
    coef[:, 3] = w2
    return matmul_cols(rig(cameras).dlt, coef.reshape(4 * c, n))


def solve_rows(T: np.ndarray) -> np.ndarray:
    """``(9, n)`` rows ``a, b, c, d, e, f`` (symmetric 3x3 upper triangle) and ``r`` -> ``(3, n)`` solutions of
    ``A X = -r``; NaN where singular (:func:`triangulate.dlt.solve_normal`, row by row)."""
    a, b, c, d, e, f, r0, r1, r2 = T
    c00 = d * f
    c00 -= e * e
    c01 = c * e
    c01 -= b * f
    c02 = b * e
    c02 -= c * d
    c11 = a * f
    c11 -= c * c
    c12 = b * c
    c12 -= a * e
    c22 = a * d
    c22 -= b * b
    det = a * c00
    det += b * c01
    det += c * c02
    scale = a * d
    scale *= f
    np.abs(scale, out=scale)
    scale *= _DEGENERATE
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.divide(-1.0, det, where=np.abs(det) > scale, out=np.full(det.shape, np.nan))
    X = np.empty((3,) + a.shape)
    for row, (p, q, s) in enumerate(((c00, c01, c02), (c01, c11, c12), (c02, c12, c22))):
        out = X[row]
        np.multiply(p, r0, out=out)
        out += q * r1
        out += s * r2
        out *= inv
    return X


@dataclass
class Residuals:
    """Normalised reprojections of points ``X (3, n)`` against :class:`Planar` observations, all ``(C, n)``:
    projections ``a, b``, inverse depths, the offsets ``dx, dy``, ``md = M (dx, dy)`` and the squared pixel
    errors ``err2`` (NaN where ``X`` is NaN or behind the camera)."""

    a: np.ndarray
    b: np.ndarray
    inv_z: np.ndarray
    dx: np.ndarray
    dy: np.ndarray
    md0: np.ndarray
    md1: np.ndarray
    err2: np.ndarray

    def assign(self, idx: np.ndarray, other: "Residuals") -> None:
        """Overwrite the columns ``idx`` with ``other``'s."""
        for name in self.__dataclass_fields__:
            getattr(self, name)[:, idx] = getattr(other, name)


def residuals(cameras: CameraGroup, X: np.ndarray, x: np.ndarray, y: np.ndarray, M: np.ndarray) -> Residuals:
    """:class:`Residuals` of ``X (3, n)`` at observations ``x, y (C, n)`` with metric ``M (3, C, n)``."""
    c = len(cameras)
    k = rig(cameras)
    p = matmul_cols(k.R, X).reshape(c, 3, -1)
    p += k.t
    z = p[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_z = np.divide(1.0, z, where=z > 0, out=np.full(z.shape, np.nan))
    a, b = p[:, 0], p[:, 1]
    a *= inv_z
    b *= inv_z
    dx, dy = a - x, b - y
    md0 = M[0] * dx
    md0 += M[1] * dy
    md1 = M[1] * dx
    md1 += M[2] * dy
    err2 = dx * md0
    err2 += dy * md1
    return Residuals(a, b, inv_z, dx, dy, md0, md1, err2)


def gauss_newton_step(cameras: CameraGroup, X: np.ndarray, obs: Planar, res: Residuals,
                      weight2: np.ndarray) -> np.ndarray:
    """One Gauss-Newton step of ``X (3, n)`` on the weighted pixel error (:func:`triangulate.dlt.gauss_newton`
    with :func:`triangulate.observations.normal_equations`), from its residuals ``res``; weights ``(C, n)``."""
    c, n = weight2.shape
    every = np.isfinite(np.sum(res.err2))            # one pass; an overflow only takes the slower branch
    fin = True if every else np.isfinite(res.err2)
    inv_z, a, b = (v if every else np.where(fin, v, 0.0) for v in (res.inv_z, res.a, res.b))
    md0, md1 = (v if every else np.where(fin, v, 0.0) for v in (res.md0, res.md1))
    w = weight2 * inv_z
    w2 = w * inv_z
    m0, m1, m2 = obs.M
    s0 = m0 * a
    s0 += m1 * b
    s1 = m1 * a
    s1 += m2 * b
    G = np.empty((c, 6, n))                           # entries 2 and 4 negated (see _Rig)
    np.multiply(m0, w2, out=G[:, 0])
    np.multiply(m1, w2, out=G[:, 1])
    np.multiply(s0, w2, out=G[:, 2])
    np.multiply(m2, w2, out=G[:, 3])
    np.multiply(s1, w2, out=G[:, 4])
    s0 *= a
    s0 += b * s1
    np.multiply(s0, w2, out=G[:, 5])
    q = np.empty((c, 3, n))                           # entry 2 negated
    np.multiply(md0, w, out=q[:, 0])
    np.multiply(md1, w, out=q[:, 1])
    md0 = a * md0
    md0 += b * md1
    np.multiply(md0, w, out=q[:, 2])
    k = rig(cameras)
    T = np.empty((9, n))
    matmul_cols(k.hessian, G.reshape(6 * c, n), T[:6])
    matmul_cols(k.gradient, q.reshape(3 * c, n), T[6:])
    delta = solve_rows(T)
    step = X + delta
    return np.where(np.isfinite(delta), step, X)


def dlt_chunk(cameras: CameraGroup, obs: Planar, min_cameras: int) -> np.ndarray:
    """``(3, n)`` weighted DLT points; NaN with fewer than ``max(min_cameras, 2)`` cameras
    (:func:`triangulate.dlt.dlt_points`)."""
    X = solve_rows(dlt_terms(cameras, obs))
    X[:, obs.seen.sum(0) < max(min_cameras, 2)] = np.nan
    return X


def refine_chunk(cameras: CameraGroup, X: np.ndarray, obs: Planar, res: Residuals, used: np.ndarray,
                 iterations: int, min_cameras: int) -> np.ndarray:
    """``iterations`` Gauss-Newton steps of ``X (3, n)`` on the ``used (C, n)`` observations, whose residuals
    at ``X`` are ``res``; NaN where fewer than ``min_cameras`` are used or the result is not finite."""
    weight2 = np.where(used, obs.w, 0.0)
    weight2 *= weight2
    for step in range(iterations):
        if step:
            res = residuals(cameras, X, obs.x, obs.y, obs.M)
        X = gauss_newton_step(cameras, X, obs, res, weight2)
    X[:, (used.sum(0) < min_cameras) | ~np.isfinite(X).all(0)] = np.nan
    return X


@dataclass(frozen=True, eq=False)
class Doubtful:
    """Points whose all-camera fit has a camera beyond the gate, points first: their indices ``idx (k,)``, the
    observations, metric ``M (k, C, 3)`` and gate ``limit (k, C)`` (px)."""

    idx: np.ndarray
    obs: Observations
    M: np.ndarray
    limit: np.ndarray

    @staticmethod
    def concat(parts: list["Doubtful"], offsets: list[int]) -> "Doubtful":
        idx = np.concatenate([p.idx + o for p, o in zip(parts, offsets)])
        u, w = (np.concatenate([getattr(p.obs, k) for p in parts]) for k in ("u", "w"))
        return Doubtful(idx, Observations(u, w, (len(idx),)), np.concatenate([p.M for p in parts]),
                        np.concatenate([p.limit for p in parts]))


def _linear(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray | None):
    """Prepared observations, the all-camera DLT points ``(3, n)`` (NaN below 2 cameras), their residuals and
    pixel errors ``(C, n)`` (inf where unobserved or not finite)."""
    obs = prepare_planar(cameras, xy, score)
    X = solve_rows(dlt_terms(cameras, obs))
    X[:, obs.seen.sum(0) < 2] = np.nan
    res = residuals(cameras, X, obs.x, obs.y, obs.M)
    with np.errstate(invalid="ignore"):
        err = np.sqrt(res.err2)
    return obs, X, res, err


def _inf_unseen(err: np.ndarray, seen: np.ndarray) -> np.ndarray:
    """``err`` with inf where unobserved or not finite (never an inlier, never in a median)."""
    return np.where(seen & np.isfinite(err), err, np.inf)


def measure_gate(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray | None, conf,
                 batch: tuple[int, ...]) -> np.ndarray:
    """:func:`triangulate.robust.measure_gate` of ``xy (C, n, 2)`` (``n`` flattens ``batch``): ``(C, G)`` px."""
    from triangulate.robust import gate_from_errors

    obs, _, _, err = _linear(cameras, xy, score)
    return gate_from_errors(_inf_unseen(err, obs.seen).T, batch, conf)


def robust_chunk(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray | None, conf, gate: np.ndarray | None,
                 batch: tuple[int, ...]) -> tuple[np.ndarray, Doubtful]:
    """:func:`triangulate.robust.robust_points` of ``xy (C, n, 2)`` (``n`` flattens ``batch``) but for the
    doubtful points: ``(n, 3)`` points, whose rows ``Doubtful.idx`` :func:`settle` must replace.

    The camera-pair search costs the same fixed Python overhead for 5 points as for 5000, so
    :func:`triangulate.points.triangulate` collects the doubtful points of all its chunks and settles them at once.
    """
    from triangulate.robust import gate_from_errors, joint_groups

    obs, X, res, err = _linear(cameras, xy, score)
    n_seen = obs.seen.sum(0)
    if gate is None:
        gate = gate_from_errors(_inf_unseen(err, obs.seen).T, batch, conf) if conf.gate == "noise" else \
            np.full((len(cameras), 1), conf.max_reproj_error_px)
    gate = np.asarray(gate, dtype=float)
    if gate.shape[1] == 1:
        limit = np.broadcast_to(gate, err.shape)                      # (C, n) px
    else:
        limit = gate[:, joint_groups(batch)[0] % gate.shape[1]]
    used = err <= limit                                               # NaN: False
    used &= obs.seen
    doubtful = np.flatnonzero((used.sum(0) < n_seen) & (n_seen >= 2))
    sub, sub_M = obs.points_first(doubtful)
    X = refine_chunk(cameras, X, obs, res, used, conf.gauss_newton_iters, max(conf.min_cameras, 2))
    return X.T, Doubtful(doubtful, sub, sub_M, np.ascontiguousarray(limit[:, doubtful].T))


def settle(cameras: CameraGroup, d: Doubtful, conf) -> np.ndarray:
    """``(k, 3)`` the doubtful points: the camera-pair search, two re-solves on the inliers, Gauss-Newton on
    them, NaN below ``min_cameras`` (:func:`triangulate.robust.robust_points`, points first)."""
    from triangulate.dlt import camera_terms, gauss_newton_points
    from triangulate.robust import _best_pair_inliers, _resolve

    if not d.idx.size:
        return np.empty((0, 3))
    terms = camera_terms(cameras, d.obs)
    inliers = _best_pair_inliers(cameras, d.obs, d.M, terms, d.limit)
    for _ in range(2):
        X, inliers = _resolve(cameras, d.obs, d.M, terms, inliers, d.limit)
    X = gauss_newton_points(cameras, X, d.obs, d.M, np.where(inliers, d.obs.w, 0.0), conf.gauss_newton_iters)
    X[(inliers.sum(1) < max(conf.min_cameras, 2)) | ~np.isfinite(X).all(-1)] = np.nan
    return X

"""The default triangulation path in a planar layout: every per-observation quantity one contiguous ``(C, n)``.

:func:`triangulate.points.triangulate` runs its chunks through here. The arithmetic is that of
:mod:`triangulate.dlt`, :mod:`triangulate.observations` and :mod:`triangulate.robust` (the same DLT normal
equations, the same first-order pixel metric, gate, camera-pair search and Gauss-Newton step), so the points
agree with theirs to float round-off; what differs is the layout. There each quantity is ``(N, C)`` or
``(N, C, k)``, points first, so every camera's column is a strided view and each step allocates its
temporaries; here ``x``, ``y``, the weights and the metric are ``(C, n)`` rows, the Newton inversion of the
lens runs in place, the per-camera sums of the normal equations are ``(k, kC) @ (kC, n)`` products, the 3x3
solves read nine contiguous rows, and the reprojection of the linear points is computed once and reused by
the gate and by the Gauss-Newton step. The chunk-level steps built on these kernels are
:mod:`triangulate.chunks`'.
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import math
import threading
from dataclasses import dataclass

import numpy as np

from capture.cameras.distortion import PlanarLenses, undistort_pinhole_planar
from capture.cameras.group import CameraGroup
from triangulate.dlt import _DEGENERATE, _basis
from triangulate.observations import _BLOCK_FLOPS, _rotation_basis, whitening

_POOL: contextvars.ContextVar[tuple[dict, dict] | None] = contextvars.ContextVar("planar_pool", default=None)
_KEPT = threading.local()  # each thread's buffers, kept between calls up to _KEEP_BYTES
_KEEP_BYTES = 64 << 20


@contextlib.contextmanager
def scratch_pool():
    """Within this block the kernels below take their ``(C, n)`` arrays from one pool, reused chunk after
    chunk and call after call (per thread, up to 64 MB): freeing and re-allocating ~8 MB of temporaries per
    chunk made the allocator hand the pages back to the system and fault them in again, ~0.6 ms a chunk.
    The arrays a kernel returns are valid until its next call; callers copy what they keep."""
    if _POOL.get() is not None:
        yield
        return
    buffers = getattr(_KEPT, "buffers", None) or {}
    token = _POOL.set((buffers, {}))
    try:
        yield
    finally:
        _POOL.reset(token)
        _KEPT.buffers = buffers if sum(b.nbytes for b in buffers.values()) <= _KEEP_BYTES else {}


def scratch(name: str, shape: tuple[int, ...], dtype=float) -> np.ndarray:
    """An uninitialised array: the pool's buffer ``name`` (grown as needed) inside :func:`scratch_pool`, else new."""
    pool = _POOL.get()
    if pool is None:
        return np.empty(shape, dtype)
    buffers, views = pool
    key = (name, shape, dtype)
    view = views.get(key)
    if view is None:
        size = math.prod(shape)
        buf = buffers.get(name)
        if buf is None or buf.size < size or buf.dtype != dtype:
            buf = buffers[name] = np.empty(size, dtype)
            views.clear()                      # no view of a dropped buffer survives
        view = views[key] = buf[:size].reshape(shape)
    return view


def _work(shape: tuple[int, ...]) -> np.ndarray:
    """``(16, *shape)`` rows for the temporaries of one phase (undistortion, metric, DLT sums, Gauss-Newton
    sums): each phase's are dead before the next begins, so they share one block and the chunk's memory
    stays ~8 MB."""
    return scratch("work", (16,) + tuple(shape))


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
        seen: ``(C, n)`` ``w > 0``.
    """

    x: np.ndarray
    y: np.ndarray
    w: np.ndarray
    M: np.ndarray
    seen: np.ndarray

    def take(self, cols) -> "Planar":
        """The observations of the points ``cols`` (indices: copies; a slice: views)."""
        return Planar(self.x[:, cols], self.y[:, cols], self.w[:, cols], self.M[:, :, cols], self.seen[:, cols])


def prepare_planar(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray | None) -> Planar:
    """``xy (C, n, 2)`` pixels and ``score (C, n)`` (None: ones) -> :class:`Planar`; as
    :func:`triangulate.observations.prepare` then :func:`~triangulate.observations.whitening`."""
    shape = xy.shape[:2]
    if score is None or not (isinstance(score, np.ndarray) and score.dtype == float and score.strides[-1] == 8):
        w = scratch("w", shape)
        np.copyto(w, 1.0 if score is None else score)
    else:
        w = score                                     # not written to: a masked copy is made below if needed
    jac = None
    if cameras.fisheye:
        u = cameras.undistort(xy)
        x, y = np.ascontiguousarray(u[..., 0]), np.ascontiguousarray(u[..., 1])
    else:
        px, py = _work(shape)[11], _work(shape)[12]
        np.copyto(px, xy[..., 0])
        np.copyto(py, xy[..., 1])
        x, y, jac = _undistort(cameras, px, py)
    ok, t = scratch("ok", shape, bool), scratch("ok_t", shape, bool)
    np.isfinite(x, out=ok)
    ok &= np.isfinite(y, out=t)
    ok &= np.greater(w, 0, out=t)
    if not ok.all():
        np.logical_not(ok, out=t)
        w = np.where(ok, w, 0.0)
        for row, value in zip((x, y) + (jac or ()), (0.0, 0.0, 1.0, 0.0, 1.0)):   # the lens at x = y = 0
            np.copyto(row, value, where=t)
    return Planar(x, y, w, _metric(cameras, x, y, jac), ok)


def _undistort(cameras: CameraGroup, px: np.ndarray, py: np.ndarray):
    """Pixels ``(C, n)`` -> undistorted normalised ``x, y (C, n)`` (pinhole lenses), and the lens Jacobian
    rows ``a, b, d`` of the last Newton step (None: none taken; see
    :func:`~capture.cameras.distortion.undistort_pinhole_planar`)."""
    k = rig(cameras)
    k00, k01, k02, k10, k11, k12 = k.Ki
    xd, yd = _work(px.shape)[9], _work(px.shape)[10]
    np.multiply(k00, px, out=xd)
    np.multiply(k11, py, out=yd)
    if k.skew:
        with np.errstate(invalid="ignore"):              # an infinite pixel times a zero entry: NaN, unusable
            xd += k01 * py
            yd += k10 * px
    xd += k02
    yd += k12
    out = scratch("x", px.shape), scratch("y", px.shape), _work(px.shape)[:9]
    return undistort_pinhole_planar(xd, yd, k.lenses, out)


def _metric(cameras: CameraGroup, x: np.ndarray, y: np.ndarray, jac=None) -> np.ndarray:
    """``(3, C, n)`` pixel metric at undistorted ``x, y (C, n)``; ``jac``: the lens Jacobian rows ``a, b, d``
    there (None: computed). The undistortion's last Newton step gives them at a point within 1e-7 of ``x, y``
    (normalised), which moves the metric by ~1e-7 of itself and a point by ~1e-10 m: saving ~30 passes."""
    if cameras.fisheye:
        M = whitening(cameras, np.stack([x.T, y.T], axis=-1))         # (n, C, 3)
        return np.ascontiguousarray(np.transpose(M, (2, 1, 0)))
    k = rig(cameras)
    a, b, d = k.lenses.jacobian(x, y, _work(x.shape)[:7])[1:4] if jac is None else jac
    M = scratch("M", (3,) + x.shape)
    if k.skew:
        k00, k01, k10, k11 = k.K
        w00, w01, w10, w11 = k00 * a + k01 * b, k00 * b + k01 * d, k10 * a + k11 * b, k10 * b + k11 * d
        M[0], M[1], M[2] = w00 * w00 + w10 * w10, w00 * w01 + w10 * w11, w01 * w01 + w11 * w11
        return M
    fx2, fy2 = k.fx2, k.fy2                           # W = diag(fx, fy) J
    bb, t = _work(x.shape)[7], _work(x.shape)[8]
    np.multiply(b, b, out=bb)
    np.multiply(a, a, out=M[0])
    M[0] *= fx2
    M[0] += np.multiply(fy2, bb, out=t)
    np.multiply(fx2, a, out=M[1])
    M[1] += np.multiply(fy2, d, out=t)
    M[1] *= b
    np.multiply(d, d, out=M[2])
    M[2] *= fy2
    M[2] += np.multiply(fx2, bb, out=t)
    return M


def dlt_terms(cameras: CameraGroup, obs: Planar) -> np.ndarray:
    """``(9, n)`` normal-equation terms summed over cameras (:func:`triangulate.dlt.summed_terms`)."""
    c, n = obs.w.shape
    coef, t = _work((c, n))[:4].reshape(c, 4, n), _work((c, n))[4]
    w2 = coef[:, 3]
    np.multiply(obs.w, obs.w, out=w2)
    np.multiply(w2, obs.x, out=coef[:, 1])
    np.multiply(w2, obs.y, out=coef[:, 2])
    np.multiply(coef[:, 1], obs.x, out=coef[:, 0])
    coef[:, 0] += np.multiply(coef[:, 2], obs.y, out=t)
    return matmul_cols(rig(cameras).dlt, coef.reshape(4 * c, n), scratch("dlt_T", (9, n)))


_COFACTORS = ((3, 5, 4, 4), (2, 4, 1, 5), (1, 4, 2, 3), (0, 5, 2, 2), (1, 2, 0, 4), (0, 3, 1, 1))  # p q - r s


def cofactors(T: np.ndarray, out: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The cofactors of the symmetric 3x3 matrices whose upper triangles are the rows ``a, b, c, d, e, f`` of
    ``T (>= 6, n)``, written into ``out (6, n)`` in the same order; returns their determinants and where they
    are regular (:func:`triangulate.dlt.solve_normal`'s test: ``|det| > |a d f| 1e-12``). Scratch arrays."""
    a, b, c, d, e, f = T[:6]
    n = a.shape
    t, det, ok = scratch("cf_t", n), scratch("cf_det", n), scratch("cf_ok", n, bool)
    for row, (p, q, r, s) in enumerate(_COFACTORS):
        np.multiply(T[p], T[q], out=out[row])
        out[row] -= np.multiply(T[r], T[s], out=t)
    np.multiply(a, out[0], out=det)
    det += np.multiply(b, out[1], out=t)
    det += np.multiply(c, out[2], out=t)
    np.multiply(a, d, out=t)
    t *= f
    np.abs(t, out=t)
    t *= _DEGENERATE
    np.greater(np.abs(det), t, out=ok)
    return det, ok


def solve_rows(T: np.ndarray, tag: str = "") -> np.ndarray:
    """``(9, n)`` rows ``a, b, c, d, e, f`` (symmetric 3x3 upper triangle) and ``r`` -> ``(3, n)`` solutions of
    ``A X = -r``; NaN where singular (:func:`triangulate.dlt.solve_normal`, row by row). ``tag`` names the
    result's scratch array (two live results need two tags)."""
    n = T.shape[1:]
    cof = scratch("sv_cof", (6,) + n)
    det, ok = cofactors(T, cof)
    c00, c01, c02, c11, c12, c22 = cof
    r0, r1, r2 = T[6:9]
    inv, t = scratch("sv_inv", n), scratch("sv_t", n)
    inv.fill(np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        np.divide(-1.0, det, where=ok, out=inv)
    X = scratch("X" + tag, (3,) + n)
    for row, (p, q, s) in enumerate(((c00, c01, c02), (c01, c11, c12), (c02, c12, c22))):
        out = X[row]
        np.multiply(p, r0, out=out)
        out += np.multiply(q, r1, out=t)
        out += np.multiply(s, r2, out=t)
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


def residuals(cameras: CameraGroup, X: np.ndarray, x: np.ndarray, y: np.ndarray, M: np.ndarray) -> Residuals:
    """:class:`Residuals` of ``X (3, n)`` at observations ``x, y (C, n)`` with metric ``M (3, C, n)``."""
    c, n = x.shape
    k = rig(cameras)
    p = matmul_cols(k.R, X, scratch("r_p", (3 * c, n))).reshape(c, 3, n)
    p += k.t
    z = p[:, 2]
    inv_z = scratch("r_inv_z", (c, n))
    inv_z.fill(np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        np.divide(1.0, z, where=np.greater(z, 0, out=scratch("r_front", (c, n), bool)), out=inv_z)
    a, b = p[:, 0], p[:, 1]
    a *= inv_z
    b *= inv_z
    dx, dy, md0, md1, err2 = (scratch("r_" + k, (c, n)) for k in ("dx", "dy", "md0", "md1", "err2"))
    t = _work((c, n))[0]
    np.subtract(a, x, out=dx)
    np.subtract(b, y, out=dy)
    np.multiply(M[0], dx, out=md0)
    md0 += np.multiply(M[1], dy, out=t)
    np.multiply(M[1], dx, out=md1)
    md1 += np.multiply(M[2], dy, out=t)
    np.multiply(dx, md0, out=err2)
    err2 += np.multiply(dy, md1, out=t)
    return Residuals(a, b, inv_z, dx, dy, md0, md1, err2)


def hessian_rows(M: np.ndarray, a: np.ndarray, b: np.ndarray, w2: np.ndarray, G: np.ndarray, s0: np.ndarray,
                 s1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The per-camera terms ``G (C, 6, n)`` of the Gauss-Newton normal matrix (entries 2 and 4 negated, see
    :class:`_Rig`) at projections ``a, b (C, n)`` with metric ``M (3, C, n)`` and weights ``w2 = weight^2 /
    z^2 (C, n)``; ``s0, s1, t`` are scratch rows (``s1`` is left holding ``M (a, b)``'s second entry)."""
    m0, m1, m2 = M
    np.multiply(m0, a, out=s0)
    s0 += np.multiply(m1, b, out=t)
    np.multiply(m1, a, out=s1)
    s1 += np.multiply(m2, b, out=t)
    np.multiply(m0, w2, out=G[:, 0])
    np.multiply(m1, w2, out=G[:, 1])
    np.multiply(s0, w2, out=G[:, 2])
    np.multiply(m2, w2, out=G[:, 3])
    np.multiply(s1, w2, out=G[:, 4])
    s0 *= a
    s0 += np.multiply(b, s1, out=t)
    np.multiply(s0, w2, out=G[:, 5])
    return G


def gauss_newton_step(cameras: CameraGroup, X: np.ndarray, obs: Planar, res: Residuals,
                      weight2: np.ndarray, tag: str = "_gn") -> np.ndarray:
    """One Gauss-Newton step of ``X (3, n)`` on the weighted pixel error (:func:`triangulate.dlt.gauss_newton`
    with :func:`triangulate.observations.normal_equations`), from its residuals ``res``; weights ``(C, n)``.
    ``tag`` names the result's scratch array."""
    c, n = weight2.shape
    every = np.isfinite(np.sum(res.err2))            # one pass; an overflow only takes the slower branch
    fin = True if every else np.isfinite(res.err2)
    inv_z, a, b = (v if every else np.where(fin, v, 0.0) for v in (res.inv_z, res.a, res.b))
    md0, md1 = (v if every else np.where(fin, v, 0.0) for v in (res.md0, res.md1))
    w, w2, s0, s1, t = _work((c, n))[9:14]
    np.multiply(weight2, inv_z, out=w)
    np.multiply(w, inv_z, out=w2)
    G = hessian_rows(obs.M, a, b, w2, _work((c, n))[:6].reshape(c, 6, n), s0, s1, t)
    q = _work((c, n))[6:9].reshape(c, 3, n)                     # entry 2 negated
    np.multiply(md0, w, out=q[:, 0])
    np.multiply(md1, w, out=q[:, 1])
    np.multiply(a, md0, out=s1)
    s1 += np.multiply(b, md1, out=t)
    np.multiply(s1, w, out=q[:, 2])
    k = rig(cameras)
    T = scratch("g_T", (9, n))
    matmul_cols(k.hessian, G.reshape(6 * c, n), T[:6])
    matmul_cols(k.gradient, q.reshape(3 * c, n), T[6:])
    delta = solve_rows(T, "_delta")
    out = scratch("X" + tag, (3, n))
    np.copyto(out, X)
    np.add(X, delta, out=out, where=np.isfinite(delta))
    return out

"""Observations prepared for triangulation: undistorted coordinates, weights, pixel metric, normal equations.

Internally everything is laid out points-first, ``(N, C, ...)`` for N flattened points and C cameras, so that
per-camera terms reshape for free into one ``(N, k C) @ (k C, m)`` product. Normalised coordinates are the
undistorted ``(x/z, y/z)`` of the camera frame. The pixel *metric* ``M = W^T W`` of an observation, with
``W`` the focal matrix times the lens Jacobian there, turns a small normalised displacement ``d`` into
``sqrt(d^T M d)`` pixels: reprojection errors in pixels to first order, without re-applying the distortion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from base.errors import ShapeError
from capture.cameras.distortion import distort_fisheye, pinhole_jacobian
from capture.cameras.group import CameraGroup

_FD_STEP = 1e-6  # normalised units: central differences of the fisheye model are then accurate to ~1e-10
# OpenBLAS threads a product once m n k >= 262 144 (65 536 x 4), and a tall-skinny one (17 000 x 24 times
# 24 x 6) then runs up to 30x slower than single-threaded on a busy 2-core machine; row blocks of at most this
# many multiply-adds stay single-threaded.
_BLOCK_FLOPS = 250_000

# Unique entries of a symmetric 3x3 matrix, row-major upper triangle.
SYM_ROWS, SYM_COLS = np.array([0, 0, 0, 1, 1, 2]), np.array([0, 1, 2, 1, 2, 2])


def matmul_rows(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A (N, K) @ B (K, M)`` computed in blocks of rows (see ``_BLOCK_FLOPS``); the same result."""
    n, k = A.shape
    rows = max(16, _BLOCK_FLOPS // max(k * B.shape[1], 1))
    out = np.empty((n, B.shape[1]))
    for start in range(0, n, rows):
        out[start:start + rows] = A[start:start + rows] @ B
    return out


@dataclass(frozen=True, eq=False)
class Observations:
    """Observations of ``N`` points by ``C`` cameras, flattened, points first.

    Attributes:
        u: ``(N, C, 2)`` undistorted normalised coordinates; 0 where missing.
        w: ``(N, C)`` weights (confidences) >= 0; 0 where missing.
        batch: the batch shape ``(...)`` that ``N`` flattens.
    """

    u: np.ndarray
    w: np.ndarray
    batch: tuple[int, ...]

    @property
    def seen(self) -> np.ndarray:
        """``(N, C)`` True where the camera observed the point with positive weight."""
        return self.w > 0

    def take(self, idx: np.ndarray) -> "Observations":
        """The observations of the points ``idx``, as a flat batch."""
        return Observations(self.u[idx], self.w[idx], (len(idx),))


def check_xy(cameras: CameraGroup, xy, score) -> tuple[np.ndarray, np.ndarray]:
    """``xy (C, ..., 2)`` and ``score (C, ...)`` (default ones) as float arrays; ShapeError on mismatch."""
    xy = np.asarray(xy, dtype=float)
    if xy.ndim < 2 or xy.shape[0] != len(cameras) or xy.shape[-1] != 2:
        raise ShapeError("xy", f"({len(cameras)}, ..., 2)", xy.shape)
    if score is None:
        return xy, np.ones(xy.shape[:-1])
    score = np.asarray(score, dtype=float)
    if score.shape != xy.shape[:-1]:
        raise ShapeError("score", str(xy.shape[:-1]), score.shape)
    return xy, score


def prepare(cameras: CameraGroup, xy, score=None) -> Observations:
    """Undistort ``xy (C, ..., 2)`` pixels; weights from ``score (C, ...)`` (NaN, negative, missing -> 0)."""
    xy, score = check_xy(cameras, xy, score)
    c = len(cameras)
    u = cameras.undistort(xy.reshape(c, -1, 2)).transpose(1, 0, 2).copy()
    finite = np.isfinite(u)
    ok = finite[..., 0] & finite[..., 1]
    w = score.reshape(c, -1).T
    ok &= w > 0  # also False for NaN scores
    w = np.where(ok, w, 0.0)
    np.copyto(u, 0.0, where=~ok[..., None])
    return Observations(u, w, xy.shape[1:-1])


def to_cameras_first(a: np.ndarray, batch: tuple[int, ...]) -> np.ndarray:
    """``(N, C, ...)`` -> ``(C, *batch, ...)``."""
    return np.moveaxis(a, 1, 0).reshape((a.shape[1],) + batch + a.shape[2:])


def whitening(cameras: CameraGroup, u: np.ndarray) -> np.ndarray:
    """``(N, C, 3)`` pixel metric ``(m00, m01, m11)`` of ``M = W^T W`` at undistorted observations ``u (N, C, 2)``.

    ``W = K[:2, :2] J`` with ``J`` the lens Jacobian, written out elementwise: a stacked ``(N, C, 2, 2)`` matmul
    costs 4x more than the whole rest of this function.
    """
    M = np.empty(u.shape[:2] + (3,))
    for c in range(len(cameras)):
        if cameras.fisheye:
            cols = []
            for k in range(2):
                h = np.zeros(2)
                h[k] = _FD_STEP
                cols.append((distort_fisheye(u[:, c] + h, cameras.dist[c])
                             - distort_fisheye(u[:, c] - h, cameras.dist[c])) / (2 * _FD_STEP))
            a, b, cc, d = cols[0][:, 0], cols[1][:, 0], cols[0][:, 1], cols[1][:, 1]
        elif np.any(cameras.dist[c]):
            a, b, cc, d = pinhole_jacobian(u[:, c, 0], u[:, c, 1], cameras.dist[c])
        else:
            a, b, cc, d = 1.0, 0.0, 0.0, 1.0
        (k00, k01), (k10, k11) = cameras.K[c, :2, :2]
        w00, w01 = k00 * a + k01 * cc, k00 * b + k01 * d
        w10, w11 = k10 * a + k11 * cc, k10 * b + k11 * d
        M[:, c, 0] = w00 ** 2 + w10 ** 2
        M[:, c, 1] = w00 * w01 + w10 * w11
        M[:, c, 2] = w01 ** 2 + w11 ** 2
    return M


def project_normalised(cameras: CameraGroup, X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points ``X (N, 3)`` -> normalised projections ``a, b (N, C)`` and inverse depths ``(N, C)`` (NaN if z <= 0)."""
    c = len(cameras)
    p = matmul_rows(X, cameras.R.transpose(2, 0, 1).reshape(3, 3 * c)).reshape(-1, c, 3) + cameras.t
    z = p[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_z = np.where(z > 0, 1.0 / z, np.nan)
    return p[..., 0] * inv_z, p[..., 1] * inv_z, inv_z


def squared_errors(cameras: CameraGroup, X: np.ndarray, u: np.ndarray, M: np.ndarray) -> np.ndarray:
    """``(N, C)`` squared pixel reprojection errors (first order) of ``X (N, 3)``; NaN if NaN or behind."""
    a, b, _ = project_normalised(cameras, X)
    dx, dy = a - u[..., 0], b - u[..., 1]
    return M[..., 0] * dx * dx + 2 * M[..., 1] * dx * dy + M[..., 2] * dy * dy


def _rotation_basis(R: np.ndarray) -> np.ndarray:
    """``(C, 6, 6)``: the unique entries of ``R^T G R`` are ``g6 @ basis`` for the unique entries ``g6`` of G."""
    E = np.zeros((6, 3, 3))
    E[np.arange(6), SYM_ROWS, SYM_COLS] = 1.0
    E[np.arange(6), SYM_COLS, SYM_ROWS] = 1.0
    return (R.transpose(0, 2, 1)[:, None] @ E[None] @ R[:, None])[:, :, SYM_ROWS, SYM_COLS]


def normal_equations(cameras: CameraGroup, X: np.ndarray, u: np.ndarray, M: np.ndarray, weight2: np.ndarray):
    """Gauss-Newton system of the weighted pixel reprojection error of each point ``X (N, 3)``.

    Args:
        u: ``(N, C, 2)`` undistorted observations; M: ``(N, C, 3)`` pixel metric (:func:`whitening`).
        weight2: ``(N, C)`` squared weights; 0 drops an observation.

    Returns:
        ``err2 (N, C)`` squared pixel errors (NaN where unusable), ``H (N, 6)`` unique entries of
        ``J^T J`` (px^2 / m^2) and ``g (N, 3)`` of ``J^T r`` (px^2 / m), both weighted.
    """
    n, c = weight2.shape
    a, b, inv_z = project_normalised(cameras, X)
    dx, dy = a - u[..., 0], b - u[..., 1]
    m0, m1, m2 = M[..., 0], M[..., 1], M[..., 2]
    md0, md1 = m0 * dx + m1 * dy, m1 * dx + m2 * dy
    err2 = dx * md0 + dy * md1
    inv_z = np.where(np.isfinite(err2), inv_z, 0.0)
    w = weight2 * inv_z
    w2 = w * inv_z
    G = np.empty((n, c, 6))
    s0, s1 = m0 * a + m1 * b, m1 * a + m2 * b
    G[..., 0], G[..., 1], G[..., 3] = m0 * w2, m1 * w2, m2 * w2
    G[..., 2], G[..., 4], G[..., 5] = -s0 * w2, -s1 * w2, (a * s0 + b * s1) * w2
    q = np.empty((n, c, 3))
    q[..., 0], q[..., 1], q[..., 2] = md0 * w, md1 * w, -(a * md0 + b * md1) * w
    np.nan_to_num(G, copy=False)
    np.nan_to_num(q, copy=False)
    H = matmul_rows(G.reshape(n, 6 * c), _rotation_basis(cameras.R).reshape(6 * c, 6))
    g = matmul_rows(q.reshape(n, 3 * c), cameras.R.reshape(3 * c, 3))
    return err2, H, g

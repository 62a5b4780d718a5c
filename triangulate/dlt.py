"""Linear triangulation: the confidence-weighted DLT on undistorted, normalised coordinates.

Camera ``c`` with pose ``P = cam_from_world (3, 4)`` and weight ``w`` observing normalised ``(x, y)`` gives the
rows ``w (x P3 - P1)`` and ``w (y P3 - P2)``. The point is the least-squares solution with homogeneous
coordinate 1 (metric points are never at infinity), i.e. of the 3x3 normal equations ``A X = -b``. Their
entries are linear in ``(w^2 (x^2 + y^2), w^2 x, w^2 y, w^2)`` per camera, so the whole batch is one matrix
product followed by a closed-form symmetric 3x3 solve: no SVD, no loop over points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from capture.cameras.group import CameraGroup
from triangulate.observations import Observations, matmul_rows

# Upper triangle of the symmetric 4x4 normal matrix that the inhomogeneous solve needs: A (6) and b (3).
_ROWS = np.array([0, 0, 0, 1, 1, 2, 0, 1, 2])
_COLS = np.array([0, 1, 2, 1, 2, 2, 3, 3, 3])
_DEGENERATE = 1e-12  # relative determinant below which the normal equations count as singular


@dataclass(frozen=True, eq=False)
class Triangulation:
    """Triangulated points with what each camera contributed.

    Attributes:
        xyz: ``(..., 3)`` world points, metres; NaN where too few consistent cameras saw the point.
        used: ``(C, ...)`` True where the camera's observation was used.
        error_px: ``(C, ...)`` reprojection error of every observation against ``xyz``, pixels (to first order
            in the lens model); NaN where unobserved or ``xyz`` is NaN.
        covariance: ``(..., 3, 3)`` covariance of ``xyz`` for 1 px observation noise (scaled by 1/score),
            m^2 per px^2 (Gauss-Newton: the inverse of the normal matrix of the used observations).
    """

    xyz: np.ndarray
    used: np.ndarray
    error_px: np.ndarray
    covariance: np.ndarray

    @property
    def cameras_used(self) -> np.ndarray:
        """``(...)`` number of cameras used per point."""
        return self.used.sum(0)


def camera_terms(cameras: CameraGroup, obs: Observations) -> np.ndarray:
    """``(N, C, 9)`` each camera's contribution to the normal equations (A's upper triangle, then b)."""
    n, c = obs.w.shape
    basis, coef = _basis(cameras), _coefficients(obs)
    terms = np.empty((n, c, 9))
    for k in range(c):
        terms[:, k] = matmul_rows(coef[:, k], basis[k])
    return terms


def summed_terms(cameras: CameraGroup, obs: Observations) -> np.ndarray:
    """``(N, 9)`` the normal-equation terms summed over cameras: one ``(N, 4C) @ (4C, 9)`` product."""
    n, c = obs.w.shape
    return matmul_rows(_coefficients(obs).reshape(n, 4 * c), _basis(cameras).reshape(4 * c, 9))


def _basis(cameras: CameraGroup) -> np.ndarray:
    """``(C, 4, 9)`` normal-equation terms per unit coefficient (see :func:`_coefficients`)."""
    P1, P2, P3 = (cameras.cam_from_world[:, k] for k in range(3))   # (C, 4) rows of each pose

    def outer(p, q):
        return p[:, :, None] * q[:, None, :]

    return np.stack([outer(P3, P3),                                    # * w^2 (x^2 + y^2)
                     -(outer(P3, P1) + outer(P1, P3)),                 # * w^2 x
                     -(outer(P3, P2) + outer(P2, P3)),                 # * w^2 y
                     outer(P1, P1) + outer(P2, P2)], axis=1)[:, :, _ROWS, _COLS]  # * w^2 -> (C, 4, 9)


def _coefficients(obs: Observations) -> np.ndarray:
    """``(N, C, 4)``: ``w^2 (x^2 + y^2), w^2 x, w^2 y, w^2`` per observation."""
    w2 = obs.w * obs.w
    x, y = obs.u[..., 0], obs.u[..., 1]
    coef = np.empty(w2.shape + (4,))
    coef[..., 3] = w2
    np.multiply(w2, x, out=coef[..., 1])
    np.multiply(w2, y, out=coef[..., 2])
    np.multiply(coef[..., 1], x, out=coef[..., 0])
    coef[..., 0] += coef[..., 2] * y
    return coef


def solve_normal(terms: np.ndarray) -> np.ndarray:
    """``(N, 9)`` summed normal-equation terms -> ``(N, 3)`` points; NaN where singular."""
    a, b, c, d, e, f, r0, r1, r2 = np.moveaxis(terms, -1, 0)
    c00, c01, c02 = d * f - e * e, c * e - b * f, b * e - c * d
    c11, c12, c22 = a * f - c * c, b * c - a * e, a * d - b * b
    det = a * c00 + b * c01 + c * c02
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = -1.0 / np.where(np.abs(det) > _DEGENERATE * np.abs(a * d * f), det, np.nan)
        X = np.stack([c00 * r0 + c01 * r1 + c02 * r2,
                      c01 * r0 + c11 * r1 + c12 * r2,
                      c02 * r0 + c12 * r1 + c22 * r2], axis=-1) * inv[:, None]
    return X


def dlt_points(cameras: CameraGroup, obs: Observations, min_cameras: int) -> np.ndarray:
    """``(N, 3)`` weighted DLT points of prepared observations; NaN with fewer than ``min_cameras``."""
    X = solve_normal(summed_terms(cameras, obs))
    X[obs.seen.sum(1) < max(min_cameras, 2)] = np.nan
    return X

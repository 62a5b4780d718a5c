"""Camera models of the viewpoint fit, as projections of centred model points with their Jacobians.

Both share the state ``(R, p)``: a rotation ``R (N, 3, 3)`` updated by increments about the camera axes
(``R <- R(phi) R``, Lowe's parametrisation) and a vector ``p``; with ``P = R @ Xc`` (model points centred on
their centroid c):

- weak perspective, ``p = (log s, t_x, t_y)``: ``u = s P_xy + t``.
- perspective, ``p = (log s, t_x, t_y, log f)``: ``u = c_img + (s P_xy + t - c_img) / D`` with
  ``D = 1 + s P_z / f``. This is a pinhole camera with focal length f whose centroid sits at depth ``f / s``
  and projects to t; as ``f -> inf`` it tends to weak perspective, so the two share starts and priors, and the
  prior on ``log f`` is the focal-length prior. ``D <= 0`` means a point at or behind the camera.
"""

from __future__ import annotations

import numpy as np

from base.poses import skew

_MIN_DEPTH_RATIO = 1e-3   # D below this counts as behind the camera: the projection is undefined


def rotated(xyz_c: np.ndarray, R: np.ndarray) -> np.ndarray:
    """``(N, K, 3)`` the points in camera axes, ``P = R @ Xc`` per frame (what both projections start from)."""
    return xyz_c @ R.transpose(0, 2, 1)


def project_weak(xyz_c: np.ndarray, R: np.ndarray, p: np.ndarray, jacobian: bool = False, P=None):
    """Weak perspective ``u = exp(p0) (R X)_xy + p[1:3]`` for N frames and, optionally, ``du/dq`` at phi = 0.

    Args:
        xyz_c: ``(N, K, 3)`` centred model points, metres.
        R: ``(N, 3, 3)``; p: ``(N, 3)`` (log s, t_x px, t_y px).
        P: ``rotated(xyz_c, R)`` when the caller has it already (None: computed).

    Returns:
        ``u (N, K, 2)`` pixels, or ``(u, du)`` with ``du (N, K, 2, 6)`` over (phi, log s, t):
        ``d(R(phi) R X)/dphi = -[R X]x``, ``du/dlog_s = s (R X)_xy``, ``du/dt = I``.
    """
    P = rotated(xyz_c, R) if P is None else P
    s = np.exp(p[:, 0])[:, None, None]
    u = s * P[..., :2] + p[:, None, 1:3]
    if not jacobian:
        return u
    sP = s * P                                                          # -[sP]x's rows x, y; s P_xy; I
    x, y, z = sP[..., 0], sP[..., 1], sP[..., 2]
    du = np.empty(u.shape + (6,))
    du[..., 0, 0], du[..., 0, 1], du[..., 0, 2], du[..., 0, 3], du[..., 0, 4], du[..., 0, 5] = 0.0, z, -y, x, 1.0, 0.0
    du[..., 1, 0], du[..., 1, 1], du[..., 1, 2], du[..., 1, 3], du[..., 1, 4], du[..., 1, 5] = -z, 0.0, x, y, 0.0, 1.0
    return u, du


def depth_ratio(xyz_c: np.ndarray, R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``(N, K)`` ``D = 1 + s P_z / f`` of the perspective model (a point's depth over the centroid's)."""
    P_z = np.einsum("nkj,nj->nk", xyz_c, R[:, 2])
    return 1.0 + np.exp(p[:, 0] - p[:, 3])[:, None] * P_z


def make_project_perspective(principal_px: np.ndarray):
    """The perspective projection (see the module docstring) with principal point ``principal_px (2,)``.

    Returns ``project(xyz_c, R, p, jacobian=False, P=None)`` like :func:`project_weak`, with ``p (N, 4)`` and
    ``du (N, K, 2, 7)`` over (phi, log s, t, log f); points with ``D <= 1e-3`` project to NaN.
    """
    c_img = np.asarray(principal_px, dtype=float)

    def project(xyz_c, R, p, jacobian=False, P=None):
        P = rotated(xyz_c, R) if P is None else P
        s, inv_f = np.exp(p[:, 0])[:, None, None], np.exp(-p[:, 3])[:, None, None]
        D = 1.0 + s[..., 0] * inv_f[..., 0] * P[..., 2]                    # (N, K)
        D = np.where(D > _MIN_DEPTH_RATIO, D, np.nan)[..., None]
        num = s * P[..., :2] + (p[:, None, 1:3] - c_img)
        u = c_img + num / D
        if not jacobian:
            return u
        dP = -skew(P)                                                     # (N, K, 3, 3) rows x, y, z
        du = np.empty(u.shape + (7,))
        du[..., :3] = (s[..., None] * dP[..., :2, :] - (num / D)[..., None] * (s * inv_f)[..., None]
                       * dP[..., 2:3, :]) / D[..., None]
        du[..., 3] = (s * P[..., :2] - (num / D) * s * inv_f * P[..., 2:3]) / D
        du[..., 4] = np.where(np.arange(2) == 0, 1.0, 0.0) / D
        du[..., 5] = np.where(np.arange(2) == 1, 1.0, 0.0) / D
        du[..., 6] = (num / D) * s * inv_f * P[..., 2:3] / D
        return u, du

    return project

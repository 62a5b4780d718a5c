"""OpenCV lens models, vectorised in numpy: distort normalised points and invert the distortion.

Both models follow OpenCV exactly (``cv2.projectPoints`` and ``cv2.fisheye.projectPoints``):

- pinhole, coefficients ``(k1, k2, p1, p2, k3)``: radial polynomial in r^2 plus tangential terms;
- fisheye, coefficients ``(k1, k2, k3, k4)``: ``theta_d = theta (1 + k1 theta^2 + ... + k4 theta^8)``.

Inversion is Newton's method on the full 2D map (pinhole) or on theta (fisheye), run to machine precision, so
that triangulating noise-free distorted projections gives back the points; ``cv2.undistortPoints`` stops after a
few fixed-point steps and is several pixels off at the image corners of a strong lens.
"""

from __future__ import annotations

import numpy as np

_NEWTON_STEPS = 20


def distort_pinhole(xy: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """Apply the OpenCV 5-coefficient model. ``xy (..., 2)`` normalised, ``dist (5,)`` -> ``(..., 2)``."""
    k1, k2, p1, p2, k3 = dist
    x, y = xy[..., 0], xy[..., 1]
    r2 = x * x + y * y
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return np.stack([xd, yd], axis=-1)


def _pinhole_jacobian(x, y, dist):
    k1, k2, p1, p2, k3 = dist
    r2 = x * x + y * y
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    dradial = k1 + r2 * (2 * k2 + 3 * k3 * r2)  # d radial / d r2
    a = radial + 2 * x * x * dradial + 2 * p1 * y + 6 * p2 * x
    b = 2 * x * y * dradial + 2 * p1 * x + 2 * p2 * y
    d = radial + 2 * y * y * dradial + 6 * p1 * y + 2 * p2 * x
    return a, b, b, d  # symmetric: dxd/dy == dyd/dx


def undistort_pinhole(xy_d: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """Invert :func:`distort_pinhole` by Newton's method. ``(..., 2)`` -> ``(..., 2)``; NaN stays NaN."""
    if not np.any(dist):
        return np.array(xy_d, dtype=float)
    x, y = xy_d[..., 0].copy(), xy_d[..., 1].copy()
    for _ in range(_NEWTON_STEPS):
        f = distort_pinhole(np.stack([x, y], axis=-1), dist)
        ex, ey = xy_d[..., 0] - f[..., 0], xy_d[..., 1] - f[..., 1]
        a, b, c, d = _pinhole_jacobian(x, y, dist)
        det = a * d - b * c
        with np.errstate(divide="ignore", invalid="ignore"):
            x = x + (d * ex - b * ey) / det
            y = y + (a * ey - c * ex) / det
    return np.stack([x, y], axis=-1)


def distort_fisheye(xy: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """Apply the OpenCV fisheye model. ``xy (..., 2)`` normalised, ``dist (4,)`` -> ``(..., 2)``."""
    r = np.hypot(xy[..., 0], xy[..., 1])
    theta = np.arctan(r)
    t2 = theta * theta
    k1, k2, k3, k4 = dist
    theta_d = theta * (1 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))))
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(r > 1e-12, theta_d / r, 1.0)
    return xy * scale[..., None]


def undistort_fisheye(xy_d: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """Invert :func:`distort_fisheye`: Newton on theta. ``(..., 2)`` -> ``(..., 2)``; NaN stays NaN."""
    k1, k2, k3, k4 = dist
    theta_d = np.hypot(xy_d[..., 0], xy_d[..., 1])
    theta = theta_d.copy()
    for _ in range(_NEWTON_STEPS):
        t2 = theta * theta
        f = theta * (1 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4)))) - theta_d
        df = 1 + t2 * (3 * k1 + t2 * (5 * k2 + t2 * (7 * k3 + t2 * 9 * k4)))
        theta = theta - f / df
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(theta_d > 1e-12, np.tan(theta) / theta_d, 1.0)
    return xy_d * scale[..., None]

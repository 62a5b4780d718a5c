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

_NEWTON_STEPS = 20  # at most; the iteration stops once converged
_TOLERANCE = 1e-14  # normalised units: far below 1e-9 px for any focal length
_QUADRATIC_STOP = 1e-7  # a converging Newton step this small leaves an error of ~its square
_BLOCK = 32768  # most points per block of the pinhole inversion: its ~20 temporaries (256 kB each) stay in cache


def distort_pinhole(xy: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """Apply the OpenCV 5-coefficient model. ``xy (..., 2)`` normalised, ``dist (5,)`` -> ``(..., 2)``."""
    k1, k2, p1, p2, k3 = dist
    x, y = xy[..., 0], xy[..., 1]
    r2 = x * x + y * y
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return np.stack([xd, yd], axis=-1)


def pinhole_jacobian(x: np.ndarray, y: np.ndarray, dist: np.ndarray):
    """Jacobian of :func:`distort_pinhole` at normalised ``(x, y)``: ``(a, b, c, d)`` = d(xd, yd)/d(x, y), row-major."""
    k1, k2, p1, p2, k3 = dist
    r2 = x * x + y * y
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    dradial = k1 + r2 * (2 * k2 + 3 * k3 * r2)  # d radial / d r2
    a = radial + 2 * x * x * dradial + 2 * p1 * y + 6 * p2 * x
    b = 2 * x * y * dradial + 2 * p1 * x + 2 * p2 * y
    d = radial + 2 * y * y * dradial + 6 * p1 * y + 2 * p2 * x
    return a, b, b, d  # symmetric: dxd/dy == dyd/dx


def _max_step(*steps: np.ndarray) -> float:
    """Largest finite absolute Newton step (NaN observations never stop or prolong the iteration)."""
    return max((float(np.max(np.abs(s), where=np.isfinite(s), initial=0.0)) for s in steps), default=0.0)


def undistort_pinhole(xy_d: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """Invert :func:`distort_pinhole` by Newton's method. ``(..., 2)`` -> ``(..., 2)``; NaN stays NaN.

    ``dist`` is ``(5,)``, or ``(C, 5)`` for ``xy_d (C, ..., 2)``: one lens per leading index, all solved in one
    vectorised iteration. Starts from the series inverse of the radial part,
    ``r = r_d (1 - k1 r_d^2 + (3 k1^2 - k2) r_d^4)``, and stops once the largest step is below
    ``_QUADRATIC_STOP`` while shrinking at least 100-fold: Newton then converges quadratically, so the remaining
    error is of the order of that step squared (< 1e-14, about 1e-11 px). A typical lens needs 3 steps over
    the whole image; at most ``_NEWTON_STEPS`` are taken.

    Points are solved in equal blocks of at most ``_BLOCK``, each block with its own stopping test: the cost is then
    linear in the number of points (the temporaries stay in cache, and one slow-converging point far out in a
    corner no longer costs every other point extra steps).
    """
    dist = np.asarray(dist, dtype=float)
    if not np.any(dist):
        return np.array(xy_d, dtype=float)
    xy_d = np.asarray(xy_d, dtype=float)
    lenses = 1 if dist.ndim == 1 else len(dist)
    flat = xy_d.reshape((lenses, -1, 2) if dist.ndim > 1 else (-1, 2))
    out = np.empty_like(flat)
    n = flat.shape[-2]
    blocks = max(-(-n * lenses // _BLOCK), 1)
    step = max(-(-n // blocks), 1)          # equal blocks: no tiny remainder paying a block's fixed cost
    for start in range(0, n, step):
        block = np.s_[..., start:start + step, :]
        out[block] = _undistort_pinhole_block(flat[block], dist)
    return out.reshape(xy_d.shape)


def _undistort_pinhole_block(xy_d: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """:func:`undistort_pinhole` of one block ``(N, 2)``, or ``(C, N, 2)`` with ``dist (C, 5)``; one stopping test."""
    shape = dist.shape[:-1] + (1,) * (xy_d.ndim - dist.ndim)
    k1, k2, p1, p2, k3 = (dist[..., k].reshape(shape) if dist.ndim > 1 else float(dist[k]) for k in range(5))
    xd, yd = xy_d[..., 0], xy_d[..., 1]
    r2 = xd * xd + yd * yd
    start = 1 + r2 * (-k1 + r2 * (3 * k1 * k1 - k2))
    x, y = xd * start, yd * start
    previous = np.inf
    for _ in range(_NEWTON_STEPS):
        dx, dy = _pinhole_newton_step(x, y, xd, yd, k1, k2, p1, p2, k3)
        x += dx
        y += dy
        step = _max_step(dx, dy)
        if _converged(step, previous):
            break
        previous = step
    return np.stack([x, y], axis=-1)


def _converged(step: float, previous: float) -> bool:
    """The Newton iteration's stopping test: a step below the tolerance, or a small step that fell quadratically."""
    return step < _TOLERANCE or (step < _QUADRATIC_STOP and step < 0.01 * previous)


def _pinhole_newton_step(x, y, xd, yd, k1, k2, p1, p2, k3):
    """One Newton step ``(dx, dy)`` of ``distort(x, y) = (xd, yd)``; in-place arithmetic to save allocations."""
    xx, yy = x * x, y * y
    xy2 = x * y
    xy2 *= 2
    r2 = xx + yy
    radial = k3 * r2
    radial += k2
    radial *= r2
    radial += k1
    radial *= r2
    radial += 1
    dradial2 = (3 * k3) * r2  # 2 d radial / d r2
    dradial2 += 2 * k2
    dradial2 *= r2
    dradial2 += k1
    dradial2 *= 2
    ex = xd - x * radial
    ex -= p1 * xy2
    ex -= p2 * (r2 + 2 * xx)
    ey = yd - y * radial
    ey -= p2 * xy2
    ey -= p1 * (r2 + 2 * yy)
    py, px = (2 * p1) * y, (2 * p2) * x
    a = xx * dradial2
    a += radial
    a += py
    a += 3 * px
    b = xy2 * dradial2  # symmetric Jacobian: dxd/dy == dyd/dx
    b *= 0.5
    b += (2 * p1) * x
    b += (2 * p2) * y
    d = yy * dradial2
    d += radial
    d += 3 * py
    d += px
    with np.errstate(divide="ignore", invalid="ignore"):
        det = a * d
        det -= b * b
        dx = d * ex
        dx -= b * ey
        dx /= det
        dy = a * ey
        dy -= b * ex
        dy /= det
    return dx, dy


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
        step = f / df
        theta = theta - step
        if _max_step(step) < _TOLERANCE:
            break
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(theta_d > 1e-12, np.tan(theta) / theta_d, 1.0)
    return xy_d * scale[..., None]


def undistort_pinhole_planar(xd: np.ndarray, yd: np.ndarray, lens: "PlanarLenses", out):
    """:func:`undistort_pinhole` of ``xd, yd (C, n)`` (contiguous rows, one lens per row): the same start and
    stopping test (one test for the whole ``(C, n)``), the Newton step of :class:`PlanarLenses` written in
    place over preallocated rows. NaN stays NaN.

    ``out``: ``(x, y, scratch)`` arrays to write into, ``(C, n)``, ``(C, n)`` and ``(9, C, n)``. Returns ``x,
    y`` and the rows ``a, b, d`` of the lens Jacobian (:meth:`PlanarLenses.jacobian`) at the start of the last
    step, which is within ``_QUADRATIC_STOP`` of the result (None when no step was taken or the iteration did
    not converge).
    """
    x, y, buf = out
    if not lens.distorted:
        np.copyto(x, xd)
        np.copyto(y, yd)
        return x, y, None
    r2, start = buf[0], buf[1]
    previous, converged = np.inf, False
    with np.errstate(invalid="ignore", over="ignore"):      # non-finite pixels stay NaN, silently
        np.multiply(xd, xd, out=r2)
        np.multiply(yd, yd, out=start)
        r2 += start
        np.multiply(lens.start2, r2, out=start)
        start -= lens.k1
        start *= r2
        start += 1
        np.multiply(xd, start, out=x)
        np.multiply(yd, start, out=y)
        for _ in range(_NEWTON_STEPS):
            step = lens.step(x, y, xd, yd, buf)
            if _converged(step, previous):
                converged = True
                break
            previous = step
    return x, y, (buf[4], buf[5], buf[6]) if converged else None


class PlanarLenses:
    """C pinhole lenses, for in-place arithmetic over ``(C, n)`` rows: each coefficient a ``(C, 1)`` column.

    The model is written ``distort(x, y) = (x S + p2 r^2, y S + p1 r^2)`` with ``S = radial + 2 p1 y + 2 p2 x``
    (the tangential terms factored), whose Jacobian is ``(S + x (x R' + 4 p2), x (y R' + 2 p1) + 2 p2 y;
    same, S + y (y R' + 4 p1))`` with ``R' = 2 d radial / d r^2``: the function of
    :func:`_pinhole_newton_step`, a Newton step in 56 array operations instead of 67.
    """

    def __init__(self, dist: np.ndarray):
        k1, k2, p1, p2, k3 = (dist[:, k, None].copy() for k in range(5))
        self.distorted = bool(np.any(dist))
        self.k1, self.k2, self.k3, self.p1, self.p2 = k1, k2, k3, p1, p2
        self.start2 = 3 * k1 * k1 - k2
        self.k3_6, self.k2_4, self.k1_2 = 6 * k3, 4 * k2, 2 * k1
        self.p1_2, self.p2_2, self.p1_4, self.p2_4 = 2 * p1, 2 * p2, 4 * p1, 4 * p2

    def jacobian(self, x, y, buf=None):
        """``S, a, b, d, r2`` at ``x, y (C, n)``, written into rows of ``buf (>= 7, C, n)`` (None: new)."""
        buf = np.empty((7,) + x.shape) if buf is None else buf
        r2, S, dr, t, a, b, d = buf[:7]
        np.multiply(x, x, out=r2)
        np.multiply(y, y, out=t)
        r2 += t
        np.multiply(self.k3, r2, out=S)                    # radial
        S += self.k2
        S *= r2
        S += self.k1
        S *= r2
        S += 1
        np.multiply(self.k3_6, r2, out=dr)                 # 2 d radial / d r2
        dr += self.k2_4
        dr *= r2
        dr += self.k1_2
        np.multiply(self.p1_2, y, out=t)
        S += t
        np.multiply(self.p2_2, x, out=t)
        S += t
        np.multiply(x, dr, out=a)
        a += self.p2_4
        a *= x
        a += S
        np.multiply(y, dr, out=d)
        d += self.p1_4
        d *= y
        d += S
        np.multiply(y, dr, out=b)
        b += self.p1_2
        b *= x
        np.multiply(self.p2_2, y, out=t)
        b += t
        return S, a, b, d, r2

    def step(self, x, y, xd, yd, buf) -> float:
        """One Newton step of ``distort(x, y) = (xd, yd)``: ``x, y`` updated in place, ``buf (9, C, n)`` the
        scratch rows; returns the largest finite absolute step."""
        S, a, b, d, r2 = self.jacobian(x, y, buf)
        ex, ey = buf[7], buf[8]
        t, det = buf[2], buf[3]                            # dr and t are spent
        np.multiply(x, S, out=ex)
        np.subtract(xd, ex, out=ex)
        np.multiply(self.p2, r2, out=t)
        ex -= t
        np.multiply(y, S, out=ey)
        np.subtract(yd, ey, out=ey)
        np.multiply(self.p1, r2, out=t)
        ey -= t
        with np.errstate(divide="ignore", invalid="ignore"):
            np.multiply(a, d, out=det)
            np.multiply(b, b, out=t)
            det -= t
            dx, dy = S, r2
            np.multiply(d, ex, out=dx)
            np.multiply(b, ey, out=t)
            dx -= t
            dx /= det
            np.multiply(a, ey, out=dy)
            np.multiply(b, ex, out=t)
            dy -= t
            dy /= det
        x += dx
        y += dy
        step = max(float(dx.max(initial=0.0)), -float(dx.min(initial=0.0)),        # no |.| pass written
                   float(dy.max(initial=0.0)), -float(dy.min(initial=0.0)))
        return step if np.isfinite(step) else _max_step(dx, dy)

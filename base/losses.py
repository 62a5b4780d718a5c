"""Robust losses, one vocabulary for every stage: ``linear``, ``huber``, ``soft_l1``, ``cauchy`` (scipy's names).

For a residual ``r`` (pixels; a signed row or a norm) and scale ``s`` (pixels), ``z = |r| / s``. Each loss is
``rho(r) = s^2 rho0(z^2)`` with scipy's ``rho0`` (``scipy.optimize.least_squares``), so ``rho ~ r^2`` for small
residuals and ``sum rho / 2`` is scipy's cost:

- ``linear``: ``rho = r^2``, weight 1 (plain least squares).
- ``huber``: ``r^2`` for ``z <= 1``, else ``s^2 (2 z - 1)``; weight ``min(1, 1 / z)``.
- ``soft_l1``: ``2 s^2 (sqrt(1 + z^2) - 1)``; weight ``1 / sqrt(1 + z^2)``.
- ``cauchy``: ``s^2 log(1 + z^2)``; weight ``1 / (1 + z^2)``.

The weights are ``rho'(r) / (2 r)``, what iteratively reweighted least squares multiplies a squared residual by.
NaN in, NaN out.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

LOSSES = ("linear", "huber", "soft_l1", "cauchy")
#: The type of a config field holding a loss name.
Loss = Literal["linear", "huber", "soft_l1", "cauchy"]


def check_loss(loss: str) -> str:
    """``loss`` if it is one of :data:`LOSSES`, else ValueError."""
    if loss not in LOSSES:
        raise ValueError(f"robust loss must be one of {LOSSES}, got {loss!r}")
    return loss


def rho(r: np.ndarray, loss: str, scale: float) -> np.ndarray:
    """``(...)`` residuals -> ``(...)`` losses, in the residuals' units squared."""
    if loss == "linear":
        return r ** 2
    z2 = (r / scale) ** 2
    if loss == "huber":
        return np.where(z2 <= 1, r ** 2, scale ** 2 * (2 * np.sqrt(z2) - 1))
    if loss == "soft_l1":
        return 2 * scale ** 2 * (np.sqrt(1 + z2) - 1)
    if loss == "cauchy":
        return scale ** 2 * np.log1p(z2)
    raise ValueError(check_loss(loss))


def irls_weights(r: np.ndarray, loss: str, scale: float) -> np.ndarray:
    """``(...)`` residuals -> ``(...)`` IRLS weights ``rho'(r) / (2 r)`` in (0, 1]."""
    if loss == "linear":
        return np.ones_like(r)
    z = np.abs(r) / scale
    if loss == "huber":
        return np.where(z <= 1, 1.0, 1.0 / np.maximum(z, 1.0))
    if loss == "soft_l1":
        return 1.0 / np.sqrt(1.0 + z ** 2)
    if loss == "cauchy":
        return 1.0 / (1.0 + z ** 2)
    raise ValueError(check_loss(loss))

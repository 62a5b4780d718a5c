"""Robust losses for the viewpoint fit, applied as iteratively reweighted least squares inside the batched
Gauss-Newton (every row's weight comes from its current residual; all arrays, no loops).

With scale ``k`` (pixels) and ``z = r / k``, each loss is normalised so that ``rho(r) ~ r^2`` for small ``r``:

- ``none``: ``rho = r^2``, weight 1 (the paper's least squares).
- ``huber``: ``rho = r^2`` for ``|z| <= 1``, else ``k^2 (2 |z| - 1)``; weight ``min(1, 1 / |z|)``.
- ``cauchy``: ``rho = k^2 log(1 + z^2)``; weight ``1 / (1 + z^2)``.
"""

from __future__ import annotations

import numpy as np

LOSSES = ("none", "huber", "cauchy")


def check_loss(loss: str) -> str:
    """``loss`` if it is one of :data:`LOSSES`, else ValueError."""
    if loss not in LOSSES:
        raise ValueError(f"robust loss must be one of {LOSSES}, got {loss!r}")
    return loss


def rho(r: np.ndarray, loss: str, scale_px: float) -> np.ndarray:
    """``(...)`` residuals, pixels -> ``(...)`` losses, px^2."""
    if loss == "none":
        return r ** 2
    z2 = (r / scale_px) ** 2
    if loss == "huber":
        return np.where(z2 <= 1, r ** 2, scale_px ** 2 * (2 * np.sqrt(z2) - 1))
    return scale_px ** 2 * np.log1p(z2)


def irls_weights(r: np.ndarray, loss: str, scale_px: float) -> np.ndarray:
    """``(...)`` residuals, pixels -> ``(...)`` IRLS weights ``rho'(r) / (2 r)`` in (0, 1]."""
    if loss == "none":
        return np.ones_like(r)
    z = np.abs(r) / scale_px
    if loss == "huber":
        return np.where(z <= 1, 1.0, 1.0 / np.maximum(z, 1.0))
    return 1.0 / (1.0 + z ** 2)

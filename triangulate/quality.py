"""Quality numbers of a reconstruction: reprojection errors, cameras used, 3D uncertainty, and a summary."""

from __future__ import annotations

import numpy as np


def pixel_noise(error_px: np.ndarray, used: np.ndarray) -> float:
    """Estimate the 2D noise (px) from the used observations' errors ``(C, ...)``.

    Each point seen by n cameras leaves 2n - 3 degrees of freedom, so ``sigma^2 = sum e^2 / sum (2n - 3)``.
    Returns NaN when no point has more than the minimum.
    """
    e2 = np.where(used & np.isfinite(error_px), error_px ** 2, 0.0).sum()
    n = used.sum(0)
    dof = np.where(n >= 2, 2 * n - 3, 0).sum()
    return float(np.sqrt(e2 / dof)) if dof > 0 else float("nan")


def uncertainty_mm(covariance: np.ndarray, sigma_px: float) -> np.ndarray:
    """``(..., 3, 3)`` covariance per px^2 (m^2) -> ``(...)`` 1-sigma 3D position uncertainty, mm."""
    trace = np.trace(covariance, axis1=-2, axis2=-1)
    with np.errstate(invalid="ignore"):
        return 1000.0 * sigma_px * np.sqrt(np.clip(trace, 0.0, None))


def _stat(values: np.ndarray, fn) -> float | None:
    values = values[np.isfinite(values)]
    return round(float(fn(values)), 4) if values.size else None


def summary(xyz: np.ndarray, error_px: np.ndarray, used: np.ndarray, uncertainty: np.ndarray,
            joint_names, sigma_px: float) -> dict:
    """JSON-ready summary of a motion ``xyz (F, J, 3)``.

    Args: ``error_px``, ``used`` ``(C, F, J)``; ``uncertainty`` ``(F, J)`` mm; ``sigma_px`` the 2D noise used.
    """
    used_err = np.where(used, error_px, np.nan)
    counts = used.sum(0)
    per_joint = {}
    for j, name in enumerate(joint_names):
        per_joint[name] = {"reconstructed_fraction": round(float(np.isfinite(xyz[:, j]).all(-1).mean()), 4)
                           if xyz.shape[0] else 0.0,
                           "mean_reproj_error_px": _stat(used_err[:, :, j], np.mean),
                           "mean_cameras_used": round(float(counts[:, j].mean()), 3) if counts.size else 0.0,
                           "mean_uncertainty_mm": _stat(uncertainty[:, j], np.mean)}
    return {
        "frames": int(xyz.shape[0]),
        "joints": len(per_joint),
        "reconstructed_fraction": round(float(np.isfinite(xyz).all(-1).mean()), 4) if xyz.size else 0.0,
        "mean_reproj_error_px": _stat(used_err, np.mean),
        "p95_reproj_error_px": _stat(used_err, lambda v: np.percentile(v, 95)),
        "observations_dropped_fraction": round(float(1 - used.sum() / max(int(np.isfinite(error_px).sum()), 1)), 4),
        "cameras_used_histogram": np.bincount(counts.ravel(), minlength=used.shape[0] + 1).tolist(),
        "pixel_noise_px": round(sigma_px, 4) if np.isfinite(sigma_px) else None,
        "mean_uncertainty_mm": _stat(uncertainty, np.mean),
        "per_joint": per_joint,
    }

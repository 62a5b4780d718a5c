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


DRIFT_RATIO = 2.0   # a camera whose median error is this many times the others' is named on the console
DRIFT_GAP_PX = 3.0  # ... and at least this many pixels above it (no warning among near noise-free cameras)


def camera_medians(error_px: np.ndarray, used: np.ndarray) -> np.ndarray:
    """``(C,)`` each camera's median reprojection error (px) over its used observations (NaN: none)."""
    flat_err, flat_used = error_px.reshape(len(error_px), -1), used.reshape(len(used), -1)
    out = np.full(len(error_px), np.nan)
    for c, (e, u) in enumerate(zip(flat_err, flat_used)):
        values = e[u & np.isfinite(e)]
        if values.size:
            out[c] = np.median(values)
    return out


def drifted_cameras(medians: np.ndarray, names) -> list[str]:
    """One line per camera that reprojects far worse than the others, from the cameras' median errors
    (:func:`camera_medians`): its median at least ``DRIFT_RATIO`` times the median of the other cameras' and
    ``DRIFT_GAP_PX`` above it, saying what to try: a camera knocked after calibration, or a poorer detector,
    shows so; ``[]`` with fewer than 3 cameras (two cameras share every error)."""
    if len(medians) < 3:
        return []
    lines = []
    for c, name in enumerate(names):
        others = np.delete(medians, c)
        others = others[np.isfinite(others)]
        if not others.size or not np.isfinite(medians[c]):
            continue
        rest = float(np.median(others))
        if medians[c] >= DRIFT_RATIO * rest and medians[c] - rest >= DRIFT_GAP_PX:
            times = f"{medians[c] / rest:.1f}x" if rest > 0 else "far"
            lines.append(f"camera {name} reprojects {times} worse than the others (median "
                         f"{medians[c]:.1f} px against {rest:.1f} px): its calibration may have moved since it was "
                         "made (a bumped tripod), or its detector is poorer; a rig refined from the subject often "
                         "helps: [refine] enabled = true in the run config, or mitori calibrate refine")
    return lines


def banded_inverse_trace_mm(ab: np.ndarray, n_joints: int) -> np.ndarray:
    """``(F, J)`` 1-sigma position uncertainty, mm, from an SPD information matrix in upper banded storage.

    The matrix is ``(u + 1, J F 3)``, joint-major and block-diagonal per joint (as
    :func:`triangulate.refine.clip_information` builds it). The diagonal of its inverse (m^2) comes from the
    banded Cholesky factor by Takahashi's recurrence, ``Z = U^-1 U^-T`` computed from the last row up within the
    band only: O(J F u^2), never the dense inverse; the 3 diagonal entries of each point sum to its variance.
    """
    from scipy.linalg import cholesky_banded

    u = ab.shape[0] - 1
    U = cholesky_banded(ab, lower=False).reshape(u + 1, n_joints, -1)    # U[u - d, :, i + d] = U_(i, i + d)
    n = U.shape[2]
    Z = np.zeros_like(U)                                                 # Z[d, :, i] = Z_(i, i + d)
    for i in range(n - 1, -1, -1):
        m = min(u, n - 1 - i)
        inv = 1.0 / U[u, :, i]
        if m:
            a = np.arange(1, m + 1)
            row = U[u - a, :, i + a]                                     # (m, J): U_(i, i + a)
            lo, hi = np.minimum.outer(a, a), np.abs(np.subtract.outer(a, a))
            block = Z[hi, :, i + lo]                                     # (m, m, J): Z_(i + a, i + b)
            Z[1:m + 1, :, i] = -inv * np.einsum("aj,abj->bj", row, block)
            Z[0, :, i] = inv * inv - inv * np.einsum("aj,aj->j", row, Z[1:m + 1, :, i])
        else:
            Z[0, :, i] = inv * inv
    variance = Z[0].reshape(n_joints, -1, 3).sum(-1)                     # (J, F) m^2
    return 1000.0 * np.sqrt(np.clip(variance, 0.0, None)).T

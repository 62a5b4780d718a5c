"""Pose-accuracy metrics used by the demo and the benchmarks."""

from __future__ import annotations

import numpy as np

from base.errors import ShapeError


def procrustes_align(pred: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """``pred (J, 3)`` moved onto ``truth (J, 3)`` by the best similarity (rotation, scale, translation).

    Umeyama's closed form over the joints finite in both; a reflection is never used.
    """
    pred, truth = np.asarray(pred, float), np.asarray(truth, float)
    if pred.shape != truth.shape or pred.ndim != 2 or pred.shape[1] != 3:
        raise ShapeError("pred/truth", "(J, 3) each, equal", pred.shape)
    ok = np.isfinite(pred).all(1) & np.isfinite(truth).all(1)
    if ok.sum() < 3:
        return np.full_like(pred, np.nan)
    mp, mt = pred[ok].mean(0), truth[ok].mean(0)
    p, t = pred[ok] - mp, truth[ok] - mt
    U, S, Vt = np.linalg.svd(t.T @ p)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    R = U @ D @ Vt
    scale = np.trace(np.diag(S) @ D) / (p * p).sum()
    return scale * (pred - mp) @ R.T + mt


def pa_mpjpe(pred: np.ndarray, truth: np.ndarray) -> float:
    """Procrustes-aligned mean per-joint position error, metres (joints finite in both; NaN if < 3)."""
    aligned = procrustes_align(pred, truth)
    return float(np.nanmean(np.linalg.norm(aligned - np.asarray(truth, float), axis=-1)))

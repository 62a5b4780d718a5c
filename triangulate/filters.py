"""Gap filling and low-pass filters for 3D trajectories ``(F, J, 3)``, vectorised over joints and axes.

NaN marks a missing joint. Filters run on gap-filled data and put the NaN back, so a filter never invents a
joint that was not reconstructed (except in the short gaps that :func:`fill_gaps` filled on purpose).
"""

from __future__ import annotations

import numpy as np

from base.errors import ShapeError


def _check(xyz) -> np.ndarray:
    xyz = np.asarray(xyz, dtype=float)
    if xyz.ndim != 3 or xyz.shape[-1] != 3:
        raise ShapeError("xyz", "(F, J, 3)", xyz.shape)
    return xyz


def gap_lengths(missing: np.ndarray) -> np.ndarray:
    """``(F, ...)`` bool -> ``(F, ...)`` length of the run of True each missing entry belongs to (0 if present)."""
    f = missing.shape[0]
    idx = np.arange(f).reshape((f,) + (1,) * (missing.ndim - 1))
    present = ~missing
    last = np.maximum.accumulate(np.where(present, idx, -1), axis=0)             # last present at or before
    nxt = np.flip(np.minimum.accumulate(np.flip(np.where(present, idx, f), 0), axis=0), 0)
    return np.where(missing, nxt - last - 1, 0)


def fill_gaps(xyz: np.ndarray, max_gap_frames: int | None = None) -> np.ndarray:
    """Linearly interpolate missing frames of each joint; copy the nearest value past the clip's ends.

    Args:
        xyz: ``(F, J, 3)`` metres, NaN where missing.
        max_gap_frames: fill only gaps of at most this many frames (None: every gap); leading and trailing
            gaps count from the clip's end.

    Returns:
        ``(F, J, 3)``; joints never present stay NaN.
    """
    xyz = _check(xyz)
    f = xyz.shape[0]
    missing = ~np.isfinite(xyz).all(-1)                                          # (F, J)
    idx = np.arange(f)[:, None]
    last = np.maximum.accumulate(np.where(~missing, idx, -1), axis=0)
    nxt = np.flip(np.minimum.accumulate(np.flip(np.where(~missing, idx, f), 0), axis=0), 0)
    lo, hi = np.where(last < 0, nxt, last), np.where(nxt >= f, last, nxt)
    ok = (lo >= 0) & (lo < f) & (hi >= 0) & (hi < f)
    lo, hi = np.clip(lo, 0, f - 1), np.clip(hi, 0, f - 1)
    j = np.arange(xyz.shape[1])[None]
    a, b = xyz[lo, j], xyz[hi, j]
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(hi > lo, (idx - lo) / (hi - lo), 0.0)[..., None]
    filled = np.where(missing[..., None], a + t * (b - a), xyz)
    keep = ~missing | ok
    if max_gap_frames is not None:
        keep &= gap_lengths(missing) <= max_gap_frames
    return np.where(keep[..., None], filled, np.nan)


def _filtered(xyz: np.ndarray, apply) -> np.ndarray:
    missing = ~np.isfinite(xyz).all(-1)
    filled = fill_gaps(xyz)
    seen = np.isfinite(filled).all(-1).all(0)                                    # joints present somewhere
    out = np.full_like(xyz, np.nan)
    if seen.any():
        out[:, seen] = apply(filled[:, seen])
    out[missing] = np.nan
    return out


def butterworth(xyz: np.ndarray, fps: float, cutoff_hz: float, order: int = 4) -> np.ndarray:
    """Zero-phase Butterworth low-pass (``filtfilt``, so the effective order doubles) along frames.

    Raises:
        ValueError: a cutoff at or above the Nyquist frequency ``fps / 2``.
    """
    xyz = _check(xyz)
    if not 0 < cutoff_hz < fps / 2:
        raise ValueError(f"cutoff_hz: expected 0 < cutoff < fps / 2 = {fps / 2:g} Hz, got {cutoff_hz}")
    from scipy import signal  # here: importing scipy.signal takes ~1 s, most runs filter nothing

    sos = signal.butter(order, cutoff_hz, fs=fps, output="sos")
    pad = min(3 * (2 * len(sos) + 1), xyz.shape[0] - 1)
    return _filtered(xyz, lambda x: signal.sosfiltfilt(sos, x, axis=0, padlen=max(pad, 0)))


def savitzky_golay(xyz: np.ndarray, window_frames: int, polyorder: int = 3) -> np.ndarray:
    """Savitzky-Golay smoothing along frames (odd ``window_frames`` > ``polyorder``; shortened for short clips)."""
    xyz = _check(xyz)
    window = min(int(window_frames), xyz.shape[0] - (1 - xyz.shape[0] % 2))
    if window <= polyorder:
        return xyz.copy()
    if window % 2 == 0:
        window -= 1
    from scipy import signal

    return _filtered(xyz, lambda x: signal.savgol_filter(x, window, polyorder, axis=0, mode="interp"))

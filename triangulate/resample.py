"""One camera's 2D track at other times: linear interpolation, and Gaussian-kernel smoothing for sync.

A camera's frame ``k`` was taken at its own time ``times[k]`` (seconds; ``k / fps`` unless the container says
otherwise). Both functions take ``xy (F, J, 2)`` pixels with NaN for a miss, ``score (F, J)``, ``times (F,)``
strictly increasing, and query times ``(Q,)``; they return ``(Q, J, 2)`` and ``(Q, J)``, NaN / 0 where the
track cannot say.
"""

from __future__ import annotations

import numpy as np

from base.errors import ShapeError

_EXACT_FRAMES = 1e-9   # a query this close to a frame (in frames) takes that frame's sample as it is


def frame_times(n_frames: int, fps: float, times=None) -> np.ndarray:
    """``(F,)`` capture times, seconds: ``times`` if given (checked), else ``k / fps``.

    Raises:
        ValueError: ``times`` of the wrong length, not finite or not strictly increasing.
    """
    if times is None:
        return np.arange(n_frames) / float(fps)
    times = np.asarray(times, dtype=float)
    if times.shape != (n_frames,):
        raise ShapeError("times", f"({n_frames},)", times.shape)
    if not np.all(np.isfinite(times)) or np.any(np.diff(times) <= 0):
        raise ValueError("times must be finite and strictly increasing (seconds)")
    return times


def _check(xy, score, times):
    xy, score, times = (np.asarray(a, dtype=float) for a in (xy, score, times))
    if xy.ndim != 3 or xy.shape[-1] != 2 or score.shape != xy.shape[:2] or times.shape != xy.shape[:1]:
        raise ShapeError("xy, score, times", "(F, J, 2), (F, J), (F,)", (xy.shape, score.shape, times.shape))
    return xy, score, times


def resample_linear(xy, score, times, query) -> tuple[np.ndarray, np.ndarray]:
    """Linear interpolation between the two frames around each query time.

    A query within 1e-9 frames of a frame takes that frame's sample unchanged (integer offsets reproduce
    the track bit for bit); otherwise both neighbours must be observed, else the result is missing. Queries
    outside ``[times[0], times[-1]]`` are missing. The score is interpolated like the position.
    """
    xy, score, times = _check(xy, score, times)
    query = np.asarray(query, dtype=float)
    out_xy = np.full(query.shape + xy.shape[1:], np.nan)
    out_score = np.zeros(query.shape + xy.shape[1:2])
    if len(times) == 0:
        return out_xy, out_score
    pos = np.interp(query, times, np.arange(len(times)), left=np.nan, right=np.nan)
    inside = np.isfinite(pos)
    lo = np.clip(np.floor(np.where(inside, pos, 0)).astype(int), 0, len(times) - 1)
    frac = np.where(inside, pos - lo, 0.0)
    exact_lo = frac < _EXACT_FRAMES
    exact_hi = frac > 1 - _EXACT_FRAMES
    hi = np.minimum(lo + 1, len(times) - 1)
    a = frac[:, None, None]
    mixed = (1 - a) * xy[lo] + a * xy[hi]                               # NaN if either neighbour is missing
    value = np.where(exact_lo[:, None, None], xy[lo], np.where(exact_hi[:, None, None], xy[hi], mixed))
    s = np.where(exact_lo[:, None], score[lo], np.where(exact_hi[:, None], score[hi],
                                                          (1 - frac[:, None]) * score[lo] + frac[:, None] * score[hi]))
    ok = inside[:, None] & np.isfinite(value).all(-1)
    out_xy[ok] = value[ok]
    out_score[ok] = s[ok]
    return out_xy, out_score


def resample_gaussian(xy, score, times, query, sigma_s: float, min_coverage: float = 0.6):
    """Local-linear Gaussian-kernel regression of the observed frames around each query time.

    Each query fits a line through the observed frames within 3 sigma, weighted by
    ``exp(-(t_k - q)^2 / (2 sigma^2))``, and takes its value at ``q``. Where the frames around ``q`` are all
    observed this is the kernel's weighted mean; where some are missing (a gap, the end of the track) the
    line keeps the estimate at ``q`` instead of drifting toward the side that was observed, which would
    shift the track in time. With ``sigma_s`` of at least one frame the noise left in the estimate hardly
    depends on where ``q`` falls between frames, unlike linear interpolation, whose noise halves midway
    between frames: a sync objective built on that would prefer half-frame offsets.

    Args:
        sigma_s: the kernel's standard deviation, seconds; at least half a frame.
        min_coverage: the observed frames' share of the full kernel weight below which the result is
            missing.

    Returns:
        ``(Q, J, 2)`` positions, ``(Q, J)`` scores (the kernel's weighted mean of the observed scores) and
        ``(Q, J)`` coverage: the observed frames' share of the full kernel weight, in [0, 1].
    """
    xy, score, times = _check(xy, score, times)
    query = np.asarray(query, dtype=float)
    n = len(times)
    out_xy = np.full(query.shape + xy.shape[1:], np.nan)
    out_score = np.zeros(query.shape + xy.shape[1:2])
    if n == 0:
        return out_xy, out_score, out_score.copy()
    dt = float(np.median(np.diff(times))) if n > 1 else 1.0
    half = int(np.ceil(3 * sigma_s / dt))
    taps = np.searchsorted(times, query)[:, None] + np.arange(-half - 1, half + 1)[None]      # (Q, T)
    inside = (taps >= 0) & (taps < n)
    taps = np.clip(taps, 0, n - 1)
    tau = (times[taps] - query[:, None]) / sigma_s
    w = np.exp(-0.5 * tau * tau) * inside
    full = np.sqrt(2 * np.pi) * sigma_s / dt     # the kernel's weight over every frame: exact to 1e-8 for sigma >= dt
    seen = np.isfinite(xy[taps]).all(-1)                               # (Q, T, J)
    wj = w[:, :, None] * seen
    s0 = wj.sum(1)                                                     # (Q, J)
    s1 = np.einsum("qtj,qt->qj", wj, tau)
    s2 = np.einsum("qtj,qt->qj", wj, tau * tau)
    x = np.where(seen[..., None], xy[taps], 0.0)
    t0 = np.einsum("qtj,qtjc->qjc", wj, x)
    t1 = np.einsum("qtj,qt,qtjc->qjc", wj, tau, x)
    det = s0 * s2 - s1 * s1
    ok = (s0 >= min_coverage * full) & (det > 1e-6 * s0 * s0)
    out_xy[ok] = (s2[ok][:, None] * t0[ok] - s1[ok][:, None] * t1[ok]) / det[ok][:, None]
    out_score[ok] = np.einsum("qtj,qtj->qj", wj, score[taps])[ok] / s0[ok]
    return out_xy, out_score, np.minimum(s0 / full, 1.0)

"""Reading a track at other times: linear interpolation and the local-linear Gaussian kernel that sync uses."""

from __future__ import annotations

import numpy as np
import pytest

from base.errors import ShapeError
from triangulate.resample import frame_times, resample_gaussian, resample_linear

FPS = 60.0


def _track(f=50, j=2):
    t = np.arange(f) / FPS
    xy = np.stack([100 + 30 * t[:, None] * np.arange(1, j + 1), 200 - 12 * t[:, None] * np.ones(j)], axis=-1)
    return t, xy, np.full((f, j), 0.8)


def test_linear_exact_at_frames_between_them_and_at_gaps():
    t, xy, score = _track()
    xy[10, 1] = np.nan
    score[10, 1] = 0.0
    out, s = resample_linear(xy, score, t, t[[3, 4]] + np.array([0.0, 0.5]) / FPS)
    np.testing.assert_array_equal(out[0], xy[3])
    np.testing.assert_allclose(out[1], (xy[4] + xy[5]) / 2, atol=1e-12)
    gap, gap_score = resample_linear(xy, score, t, np.array([9.5, 10.0, 10.5, -1.0, 60.0]) / FPS)
    assert np.isnan(gap[:, 1]).all() and np.all(gap_score[:, 1] == 0)
    assert np.isfinite(gap[:3, 0]).all() and np.isnan(gap[3:]).all()


def test_gaussian_noise_does_not_depend_on_the_phase():
    """Linear interpolation halves white noise's variance midway between frames (0.50 vs 1.00); the kernel
    leaves 1 / (2 sqrt(pi) sigma) = 0.2821 of it at every phase (measured 0.2804 at 0, 0.25 and 0.5)."""
    rng = np.random.default_rng(0)
    t = np.arange(4000) / FPS
    xy, score = rng.normal(0, 1, (4000, 1, 2)), np.ones((4000, 1))
    kernel, linear = [], []
    for phase in (0.0, 0.25, 0.5):
        q = t[10:-10] + phase / FPS
        kernel.append(resample_gaussian(xy, score, t, q, 1 / FPS)[0].var())
        linear.append(resample_linear(xy, score, t, q)[0].var())
    assert np.ptp(kernel) / np.mean(kernel) < 0.01 and abs(np.mean(kernel) - 0.2821) < 0.01
    assert linear[0] == pytest.approx(1.0, abs=0.05) and linear[2] == pytest.approx(0.5, abs=0.05)


def test_gaussian_keeps_a_moving_point_in_time_across_gaps_and_ends():
    """Local-linear: a uniformly moving point is returned exactly wherever the kernel is covered enough,
    even where frames are missing on one side (a kernel mean would lag toward the observed side)."""
    t, xy, score = _track()
    xy[20:23] = np.nan
    q = np.linspace(0.5, 48.5, 97) / FPS
    out, s, coverage = resample_gaussian(xy, score, t, q, 1 / FPS)
    truth = np.stack([100 + 30 * q[:, None] * np.arange(1, 3), 200 - 12 * q[:, None] * np.ones(2)], axis=-1)
    ok = np.isfinite(out).all(-1)
    assert ok.mean() > 0.9                                             # measured: 0.93
    np.testing.assert_allclose(out[ok], truth[ok], atol=1e-9)          # measured: 1e-13 px
    assert np.all(coverage[~ok] < 0.6) and np.all(coverage <= 1.0) and np.allclose(s[ok], 0.8)


def test_frame_times_and_shapes():
    np.testing.assert_allclose(frame_times(3, 30.0), [0, 1 / 30, 2 / 30])
    np.testing.assert_array_equal(frame_times(2, 30.0, [0.5, 0.6]), [0.5, 0.6])
    with pytest.raises(ValueError, match="strictly increasing"):
        frame_times(2, 30.0, [0.5, 0.5])
    with pytest.raises(ShapeError):
        frame_times(3, 30.0, [0.5, 0.6])
    with pytest.raises(ShapeError):
        resample_linear(np.zeros((4, 2)), np.zeros(4), np.arange(4.0), [0.5])

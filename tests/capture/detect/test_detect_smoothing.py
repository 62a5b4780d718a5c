"""The One Euro filter of BlazePose's crop: known answers for a still point, a ramp and a restart."""

from __future__ import annotations

import numpy as np
import pytest

from capture.detect.smoothing import BETA, MIN_CUTOFF, one_euro


def run(values, times, scale=500.0):
    state, out = None, []
    for v, t in zip(values, times):
        y, state = one_euro(np.array([v]), t, scale, state)
        out.append(y[0])
    return np.array(out)


def test_a_still_point_stays():
    np.testing.assert_array_equal(run([7.0] * 20, np.arange(20) / 60), [7.0] * 20)


def test_a_ramp_lags_by_the_ema_steady_state():
    """1 px per frame at 60 Hz on a 500-px object: speed 0.12 sizes/s, cutoff 0.01 + 10 x 0.12 Hz; an EMA
    with that alpha trails a ramp by (1 - alpha) / alpha frames."""
    hz, n = 60.0, 400
    out = run(np.arange(n, dtype=float), np.arange(n) / hz)
    cutoff = MIN_CUTOFF + BETA * 1.0 * hz / 500.0
    alpha = 1.0 / (1.0 + hz / (2 * np.pi * cutoff))
    assert (n - 1) - out[-1] == pytest.approx((1 - alpha) / alpha, rel=1e-6)      # 7.89 px


def test_a_time_that_does_not_advance_restarts():
    state = one_euro(np.array([1.0]), 1.0, 100.0, None)[1]
    state = one_euro(np.array([5.0]), 1.1, 100.0, state)[1]
    value, restarted = one_euro(np.array([9.0]), 1.1, 100.0, state)
    assert value[0] == 9.0 and restarted[0] == 1.1

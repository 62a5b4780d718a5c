"""The One Euro filter (Casiez et al., CHI 2012) as MediaPipe's LandmarksSmoothingCalculator applies it.

BlazePose crops each frame around the previous frame's two alignment points; MediaPipe smooths those points
(heavily when still, lightly when moving fast) so that the crop, and with it the landmarks, do not jitter.
The landmarks themselves are returned unsmoothed. State per filtered value: the last raw value, the last
filtered value and the last filtered speed, plus the last time and sampling rate of the whole set.
"""

from __future__ import annotations

import numpy as np

MIN_CUTOFF = 0.01      # Hz, cutoff when still (pose_landmark_filtering.pbtxt, auxiliary landmarks)
BETA = 10.0            # cutoff increase per unit of speed (object sizes per second)
SPEED_CUTOFF = 1.0     # Hz, cutoff of the speed estimate
START_HZ = 30.0        # sampling rate assumed until two times are known (MediaPipe's default)


def _alpha(cutoff, hz: float):
    tau = 1.0 / (2.0 * np.pi * cutoff)
    return 1.0 / (1.0 + tau * hz)


def one_euro(value: np.ndarray, time_s: float, scale: float, state: np.ndarray | None):
    """Filter one sample of K values.

    Args:
        value: ``(K,)`` the new raw values (pixels).
        time_s: its time, seconds.
        scale: the object's size in the same unit (speeds are measured in object sizes per second).
        state: ``(2 + 3K,)`` from the previous call, or None (or empty) to start.

    Returns:
        ``(filtered (K,), new state)``. A time not after the last one returns the value unfiltered, as
        MediaPipe does, and restarts the filter.
    """
    k = len(value)
    if state is None or state.size == 0 or not time_s > state[0]:
        return value.copy(), np.concatenate([[time_s, START_HZ], value, value, np.zeros(k)])
    last_time = state[0]
    raw, smooth, speed = state[2:2 + k], state[2 + k:2 + 2 * k], state[2 + 2 * k:]
    hz = 1.0 / (time_s - last_time)
    new_speed = speed + _alpha(SPEED_CUTOFF, hz) * ((value - raw) / scale * hz - speed)
    a = _alpha(MIN_CUTOFF + BETA * np.abs(new_speed), hz)
    filtered = smooth + a * (value - smooth)
    return filtered, np.concatenate([[time_s, hz], value, filtered, new_speed])

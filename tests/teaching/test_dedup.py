"""Duplicate removal (paper §4.1): a known pause is dropped, moving frames are kept, idempotent."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from base.joints import COCO17, PARTS_4
from teaching.dedup import body_axes, remove_duplicates


def _motion_with_pause(rng):
    """40 frames: moving 0-9 (2 cm/frame), paused 10-29 (0.5 mm jitter), moving again 30-39."""
    base = rng.normal(0, 0.3, (17, 3))
    steps = np.zeros(40)
    steps[1:10] = 0.02
    steps[30:] = 0.02
    offset = np.cumsum(steps)[:, None, None] * np.array([1.0, 0.0, 0.0])
    jitter = rng.uniform(-0.0005, 0.0005, (40, 17, 3))
    return base + offset + jitter


def test_pause_is_dropped(rng):
    xyz = _motion_with_pause(rng)
    kept = remove_duplicates(xyz, COCO17, threshold_m=0.01)
    # every moving frame moved 2 cm >= 1 cm: kept; the pause (< 1 mm total jitter) collapses onto frame 9;
    # frame 30 has moved 2 cm from frame 9: kept.
    np.testing.assert_array_equal(kept, list(range(10)) + list(range(30, 40)))


def test_idempotent_and_zero_threshold(rng):
    xyz = _motion_with_pause(rng)
    kept = remove_duplicates(xyz, COCO17, 0.01)
    again = remove_duplicates(xyz[kept], COCO17, 0.01)
    np.testing.assert_array_equal(again, np.arange(len(kept)))
    np.testing.assert_array_equal(remove_duplicates(xyz, COCO17, 0.0), np.arange(40))


def test_nan_frame_is_kept(rng):
    xyz = np.repeat(rng.normal(0, 0.3, (1, 17, 3)), 5, axis=0)
    xyz[2, 5] = np.nan
    # frame 2 cannot be compared (NaN): kept. Frame 3 cannot be compared with frame 2 either, so the first
    # complete frame after the gap is kept too: the incomplete frame never stands for the pose that follows.
    np.testing.assert_array_equal(remove_duplicates(xyz, COCO17, 0.01), [0, 2, 3])


def test_one_part_moving_keeps_the_frame(rng):
    xyz = np.repeat(rng.normal(0, 0.3, (1, 17, 3)), 3, axis=0)
    xyz[1:, COCO17.index("right_elbow"), 2] += 0.05  # only the right upper arm (and forearm) move
    np.testing.assert_array_equal(remove_duplicates(xyz, COCO17, 0.01, PARTS_4), [0, 1])


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 1000), threshold=st.floats(0.001, 0.2))
def test_idempotent_property(seed, threshold):
    xyz = np.cumsum(np.random.default_rng(seed).normal(0, 0.01, (60, 17, 3)), axis=0)
    kept = remove_duplicates(xyz, COCO17, threshold)
    np.testing.assert_array_equal(remove_duplicates(xyz[kept], COCO17, threshold), np.arange(len(kept)))


def test_body_axes_shape(rng):
    xyz = rng.normal(size=(3, 17, 3))
    axes = body_axes(xyz, COCO17, PARTS_4)
    assert axes.shape == (3, 4, 2, 3)
    np.testing.assert_array_equal(axes[:, 0, 0], xyz[:, COCO17.index("left_shoulder")])

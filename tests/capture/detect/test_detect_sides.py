"""Left/right swaps: found by continuity over time on synthetic tracks with known swapped stretches."""

from __future__ import annotations

import numpy as np
import pytest

from base.joints import COCO17, mirror_name
from capture.detect.sides import find_swaps, fix_sides, side_groups

NAMES = COCO17 + ("left_big_toe", "right_big_toe")
F = 100


def figure(rng, half_width: float = 60.0, arms: float = 1.0, noise: float = 1.0) -> np.ndarray:
    """``(F, J, 2)`` a stick figure ~450 px tall swaying and swinging its arms, facing the camera (its left on
    the image's right); joints move ~2-6 px per frame, ``noise`` px Gaussian on top. ``arms`` scales how far
    the arms stand out and swing (0 with a small ``half_width``: a side view, left over right)."""
    t = np.arange(F)[:, None]
    x0 = 500 + 40 * np.sin(t / 20)
    y0 = 500 + 10 * np.cos(t / 15)
    hip = 0.6 * half_width
    offsets = {"nose": (0, -200), "eye": (12, -210), "ear": (25, -205), "shoulder": (half_width, -150),
               "elbow": (half_width + 15 * arms, -80), "wrist": (half_width + 20 * arms, -20), "hip": (hip, 0),
               "knee": (hip, 120), "ankle": (hip, 230), "big_toe": (hip + 15, 245)}
    xy = np.zeros((F, len(NAMES), 2))
    for j, name in enumerate(NAMES):
        side, _, part = name.partition("_") if name != "nose" else ("", "", "nose")
        dx, dy = offsets[part]
        sign = 1 if side == "left" else -1 if side == "right" else 0
        swing = 25 * arms * np.sin(t / 8 + (0 if sign > 0 else np.pi)) if part in ("elbow", "wrist") else 0
        xy[:, j, 0] = (x0 + sign * dx + swing)[:, 0] if sign else x0[:, 0]
        xy[:, j, 1] = (y0 + dy)[:, 0]
    return xy + rng.normal(0, noise, xy.shape)


def swap(xy: np.ndarray, frames) -> np.ndarray:
    out = xy.copy()
    mirror = [NAMES.index(mirror_name(n)) for n in NAMES]
    out[frames] = xy[frames][:, mirror]
    return out


def test_groups():
    groups = side_groups(NAMES)
    assert set(groups) == {"face", "body"}
    left, right = groups["body"]
    assert [NAMES[i] for i in left] == ["left_shoulder", "left_elbow", "left_wrist", "left_hip", "left_knee",
                                         "left_ankle", "left_big_toe"]
    assert [mirror_name(NAMES[i]) for i in right] == [NAMES[i] for i in left]


def test_swapped_stretches_are_found_exactly(rng):
    truth = np.zeros(F, bool)
    truth[10:25] = truth[40] = truth[60:90] = True
    found = find_swaps(swap(figure(rng), truth), NAMES)
    np.testing.assert_array_equal(found["body"], truth)
    # the face swapped too, but its left and right points are only 24-50 px apart, 1-2x the motion unit (5 % of
    # the figure's 485 px): continuity clearly contradicts the labels only for the one-frame swap
    assert np.flatnonzero(found["face"]).tolist() == [40]


def test_fix_sides_restores_the_track(rng):
    clean = figure(rng)
    truth = np.zeros(F, bool)
    truth[33:35] = truth[47:62] = True
    score = np.tile(np.linspace(0.5, 1.0, len(NAMES)), (F, 1))
    xy, fixed_score, swapped = fix_sides(swap(clean, truth), swap(score[..., None], truth)[..., 0], NAMES)
    np.testing.assert_array_equal(swapped, truth)
    body = [NAMES.index(n) for n in NAMES if n.endswith(("shoulder", "elbow", "wrist", "hip", "knee", "ankle", "toe"))]
    np.testing.assert_allclose(xy[:, body], clean[:, body])      # (the face: see the test above)
    np.testing.assert_allclose(fixed_score[:, body], score[:, body])


def test_a_side_view_keeps_the_detectors_labels(rng):
    """Left and right 3 px apart (side view): continuity cannot tell, so nothing is swapped."""
    xy = figure(rng, half_width=3.0, arms=0.0)
    truth = np.zeros(F, bool)
    truth[20:30] = True
    found = find_swaps(swap(xy, truth), NAMES)
    assert not found["body"].any()


def test_a_gap_starts_a_new_chain(rng):
    """After 20 missing frames the swapped stretch that follows is judged by the frames after it."""
    truth = np.zeros(F, bool)
    truth[50:60] = True
    xy = swap(figure(rng), truth)
    xy[30:50] = np.nan
    found = find_swaps(xy, NAMES)["body"]
    np.testing.assert_array_equal(found, truth)


def test_the_majority_labelling_wins(rng):
    """A track that starts swapped for 30 frames: the 70 others define left and right."""
    truth = np.zeros(F, bool)
    truth[:30] = True
    np.testing.assert_array_equal(find_swaps(swap(figure(rng), truth), NAMES)["body"], truth)


@pytest.mark.parametrize("frames", [0, 1])
def test_too_short_or_empty_tracks(frames):
    xy = np.full((frames, len(NAMES), 2), np.nan)
    assert not any(v.any() for v in find_swaps(xy, NAMES).values())

"""Shared scene of the web page's tests: a synthetic broadcast clip with known joint pixels and a teaching set."""

from __future__ import annotations

import cv2
import pytest

from mitori.synthetic import batting_swing, body_proportions, squat
from mitori.synthetic.broadcast_clip import render_broadcast_clip
from teaching.teaching_set import TeachingSet

#: Swing frames the clip shows (mid-swing, where the pose changes fastest, 4 apart).
CLIP_FRAMES = (80, 84, 88)


@pytest.fixture(scope="session")
def scene(tmp_path_factory):
    """``(root, clip, teaching set path)``: the clip's frames as PNGs in ``root/frames``; the teaching set holds
    the same swing (and a squat), so each frame's answer is the swing frame it shows."""
    root = tmp_path_factory.mktemp("web_scene")
    body = body_proportions(1.75)
    swing = batting_swing(body, seed=0, name="swing")
    clip = render_broadcast_clip(swing, CLIP_FRAMES, seed=0)
    (root / "frames").mkdir()
    for k, image in enumerate(clip.images):
        cv2.imwrite(str(root / "frames" / f"frame_{k:03d}.png"), image)
    with TeachingSet(root / "set.h5", "w") as ts:
        ts.add_motion(swing)
        ts.add_motion(squat(body, seed=0, name="squat"))
    return root, clip, root / "set.h5"

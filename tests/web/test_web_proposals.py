"""``mitori annotate --detect`` with the real detector (BlazePose through LiteRT) on vendored Pose2Sim demo frames
(BSD-3-Clause, see tests/data/pose2sim_demo_frames/LICENSE): the proposals land on MediaPipe's own joints, for the
person nearest the clicks, and in a far view once the page says where to look."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from base.joints import LIMB_JOINTS
from mitori.web.app import WebApp
from mitori.web.frames import open_clip

pytest.importorskip("ai_edge_litert")

DATA = Path(__file__).resolve().parents[1] / "data" / "pose2sim_demo_frames"
REFERENCE = json.loads((DATA / "mediapipe_reference.json").read_text())["frames"]


@pytest.fixture(scope="module")
def proposer():
    from mitori.web.proposals import Proposer

    return Proposer()


def propose(proposer, image_path: Path, request=None) -> dict:
    return WebApp("annotate", clip=open_clip(image_path, 30.0), proposer=proposer).proposals(0, request)


def errors(joints: dict, name: str, scale: float = 1.0, offset=(0.0, 0.0)) -> np.ndarray:
    """Pixel distance of each proposed joint to MediaPipe's, in an image that shows ``name`` scaled and moved."""
    truth = {j: np.array(REFERENCE[name][j][:2]) * scale + offset for j in joints}
    return np.array([np.hypot(*(np.array(joints[j][:2]) - truth[j])) for j in joints])


def clicks(name: str, joints, scale: float = 1.0, offset=(0.0, 0.0), off_px: float = 4.0) -> dict:
    """Clicks a few pixels off MediaPipe's joints (a user's, or those of the frame before)."""
    return {j: (np.array(REFERENCE[name][j][:2]) * scale + offset + off_px).tolist() for j in joints}


@pytest.mark.parametrize("name", sorted(REFERENCE))
def test_proposals_land_on_the_joints(proposer, name):
    reply = propose(proposer, DATA / name)
    assert set(reply["joints"]) == set(LIMB_JOINTS) and "12 joints proposed" in reply["message"]
    d = errors(reply["joints"], name)
    # measured: median 0.19-0.55 px, max 0.8-4.3 px (test_blazepose_frames' numbers: the same pipeline)
    assert np.median(d) < 1.0 and d.max() < 8.0
    assert all(0.3 <= v[2] <= 1.0 for v in reply["joints"].values())


def test_the_person_nearest_the_clicks_else_the_largest(proposer, tmp_path):
    """Two people side by side (cam01's subject left, cam04's right, 495 and 558 px tall)."""
    path = tmp_path / "two.png"
    cv2.imwrite(str(path), np.hstack([cv2.imread(str(DATA / "cam01_0040.jpg")),
                                      cv2.imread(str(DATA / "cam04_0040.jpg"))]))
    largest = errors(propose(proposer, path)["joints"], "cam04_0040.jpg", offset=(540, 0))
    assert np.median(largest) < 4.0                      # measured 1.9 px
    near = propose(proposer, path, {"near": clicks("cam01_0040.jpg", ("left_shoulder", "right_shoulder"))})
    d = errors(near["joints"], "cam01_0040.jpg")
    assert len(d) == 12 and np.median(d) < 6.0 and d.max() < 15.0       # measured 2.7 px, max 5.9 px
    assert "nearest the clicks" in near["message"]


@pytest.fixture(scope="module")
def far_view(tmp_path_factory):
    """A 1920x1080 frame with cam04's subject 140 px tall (the frame scaled by 1/4, the edges replicated)."""
    small = cv2.resize(cv2.imread(str(DATA / "cam04_0040.jpg")), None, fx=0.25, fy=0.25, interpolation=cv2.INTER_AREA)
    frame = cv2.copyMakeBorder(small, 400, 1080 - 400 - small.shape[0], 1200, 1920 - 1200 - small.shape[1],
                               cv2.BORDER_REPLICATE)
    path = tmp_path_factory.mktemp("far") / "far.png"
    cv2.imwrite(str(path), frame)
    return path


def test_a_far_player_is_found_where_the_page_looks(proposer, far_view):
    whole = propose(proposer, far_view)
    assert whole["joints"] == {} and "nobody found (in the whole frame); zoom onto the player" in whole["message"]
    view = propose(proposer, far_view, {"view": [1100, 330, 1486, 700]})       # zoomed in about the player
    d = errors(view["joints"], "cam04_0040.jpg", 0.25, (1200, 400))
    assert len(d) == 12 and np.median(d) < 3.0 and d.max() < 8.0             # measured 1.0 px, max 1.6 px
    before = clicks("cam04_0040.jpg", LIMB_JOINTS, 0.25, (1200, 400), off_px=5.0)    # the frame before's clicks
    near = propose(proposer, far_view, {"near": before})
    d = errors(near["joints"], "cam04_0040.jpg", 0.25, (1200, 400))
    assert len(d) == 12 and np.median(d) < 3.0 and d.max() < 8.0             # measured 0.8 px, max 1.3 px

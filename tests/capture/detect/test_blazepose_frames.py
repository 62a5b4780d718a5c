"""BlazePose as mitori runs it (LiteRT + its own pre/post-processing) against MediaPipe's own output."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from base.joints import LIMB_JOINTS
from capture.keypoints.layouts import BLAZEPOSE_33

pytest.importorskip("ai_edge_litert")

DATA = Path(__file__).resolve().parents[2] / "data" / "pose2sim_demo_frames"
REFERENCE = json.loads((DATA / "mediapipe_reference.json").read_text())["frames"]


@pytest.fixture(scope="module")
def blazepose():
    from capture.detect.blazepose import BlazePose

    return BlazePose()


@pytest.mark.parametrize("name", sorted(REFERENCE))
def test_joints_match_mediapipe(blazepose, name):
    image = cv2.imread(str(DATA / name))
    people = blazepose.detect(image, None, 1)
    assert len(people) == 1 and people.person_score[0] > 0.5
    ref = np.array([REFERENCE[name][j] for j in blazepose.joint_names])
    d = np.linalg.norm(people.xy[0] - ref[:, :2], axis=-1)
    # measured: median 0.18-0.40 px, max 1.4-4.3 px (cam02's right knee) on these ~450-px-tall people; the
    # margin covers other CPUs' kernels and JPEG decoders. A wrong convention (half a pixel, a flipped axis, an
    # unrotated crop) moves every joint by 0.5 px to hundreds of pixels.
    assert np.median(d) < 1.0
    assert d.max() < 8.0
    limbs = [blazepose.joint_names.index(j) for j in LIMB_JOINTS]
    assert d[limbs].max() < 8.0
    # visibility: measured within 0.016 of MediaPipe's
    assert np.abs(people.score[0] - ref[:, 2]).max() < 0.05


def test_the_subject_not_the_bystander(blazepose):
    """cam01 shows a bystander further back: the person kept is the subject, who fills the frame's middle."""
    image = cv2.imread(str(DATA / "cam01_0040.jpg"))
    squares = blazepose.detect_squares(image)
    assert len(squares) >= 1
    hips = np.array(REFERENCE["cam01_0040.jpg"]["left_hip"][:2])
    assert np.linalg.norm(squares[0, :2] - hips) < 0.25 * squares[0, 2]


def test_tracking_from_the_last_pose(blazepose):
    """The next frame's square comes from the landmarks; running from it (no detector) finds the same pose."""
    image = cv2.imread(str(DATA / "cam04_0040.jpg"))
    first = blazepose.detect(image, None, 1)
    again = blazepose.detect(image, first, 1)
    assert len(again) == 1
    # measured 3.6 px median (2.9-3.7 on the four frames): the square from the landmarks differs from the
    # detector's, and the model's answer moves with its crop; a lost or misplaced crop moves joints by 100s of px
    assert np.median(np.linalg.norm(again.xy[0] - first.xy[0], axis=-1)) < 8.0


def test_an_empty_image_has_nobody(blazepose):
    people = blazepose.detect(np.zeros((480, 270, 3), np.uint8), None, 1)
    assert len(people) == 0
    assert people.xy.shape == (0, len(BLAZEPOSE_33.joints), 2)

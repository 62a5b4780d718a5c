"""BODY_25 and BODY_25B share a keypoint count: the reader tells them apart by the data, or says it cannot."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from base.errors import InputError
from capture.keypoints import BODY_25, BODY_25B, read_detections, read_tracks
from capture.keypoints.layouts import face_spread_ratio

DATA = Path(__file__).resolve().parents[1] / "data" / "pose2sim_openpose"   # real BODY_25B JSON, 10 frames


def _raw(folder: Path) -> list[list[np.ndarray]]:
    """Every frame's people as ``(25, 3)`` rows in the file's order."""
    return [[np.reshape(p["pose_keypoints_2d"], (-1, 3)) for p in json.loads(f.read_text())["people"]]
            for f in sorted(folder.glob("*.json"))]


def _write(folder: Path, frames: list[list[np.ndarray]]) -> Path:
    folder.mkdir(parents=True)
    for k, people in enumerate(frames):
        doc = {"people": [{"pose_keypoints_2d": p.ravel().tolist()} for p in people]}
        (folder / f"clip_{k:012d}_keypoints.json").write_text(json.dumps(doc))
    return folder


def _as_body_25(row: np.ndarray) -> np.ndarray:
    """A BODY_25B person rewritten in BODY_25's order (pelvis: the hips' midpoint) -- the same body, the other
    layout."""
    by_name = {name: row[k] for k, name in enumerate(BODY_25B.joints)}
    hips = (by_name["left_hip"] + by_name["right_hip"]) / 2
    by_name["pelvis"] = hips if min(by_name["left_hip"][2], by_name["right_hip"][2]) > 0 else np.zeros(3)
    return np.array([by_name[name] for name in BODY_25.joints])


@pytest.mark.parametrize("camera", ["cam1_json", "cam2_json", "cam3_json", "cam4_json"])
def test_real_body_25b_is_recognised(camera):
    told = read_detections(DATA / camera)
    given = read_detections(DATA / camera, layout="BODY_25B")
    assert told.joint_names == given.joint_names
    np.testing.assert_array_equal(told.xy, given.xy)
    np.testing.assert_array_equal(told.score, given.score)


def test_the_same_body_in_body_25_order_is_recognised(tmp_path):
    frames = [[_as_body_25(p) for p in people] for people in _raw(DATA / "cam1_json")]
    det = read_detections(_write(tmp_path / "c", frames))
    ref = read_detections(DATA / "cam1_json", layout="BODY_25B")
    assert "pelvis" in det.joint_names and "head_top" not in det.joint_names
    for joint in ("right_knee", "left_wrist", "nose", "right_ankle"):
        np.testing.assert_array_equal(det.xy[:, :, det.joint_names.index(joint)],
                                      ref.xy[:, :, ref.joint_names.index(joint)])


def test_measured_face_spread():
    """The right reading's face is ~0.09 of the body's spread on camera 1, the wrong one's 1.1 (measured); the
    thresholds (0.25, and a factor 2 between readings) sit between."""
    rows = np.array([p for people in _raw(DATA / "cam1_json") for p in people])
    xy = np.where(rows[..., 2:] > 0, rows[..., :2], np.nan)
    assert face_spread_ratio(xy, BODY_25B) < 0.15 and face_spread_ratio(xy, BODY_25) > 0.8


def test_undecidable_is_an_error_naming_both(tmp_path):
    rng = np.random.default_rng(12)
    noise = [[np.column_stack([rng.uniform(0, 1000, (25, 2)), np.full(25, 0.9)])] for _ in range(5)]
    folder = _write(tmp_path / "noise", noise)
    with pytest.raises(InputError, match=r"noise: 25 keypoints per person could be BODY_25 or BODY_25B"):
        read_detections(folder)
    with pytest.raises(InputError, match="BODY_25 or BODY_25B"):
        read_tracks([folder], fps=30.0)
    assert read_detections(folder, layout="BODY_25").joint_names[1] == "left_eye"   # an explicit layout is obeyed

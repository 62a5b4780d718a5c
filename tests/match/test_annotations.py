"""Annotation files: strict validation with clear errors, and the round trip."""

import json

import pytest
from test_matcher import make_library, synthetic_motion

from base.errors import InputError
from match.annotations import AnnotatedFrame, Annotations, load_annotations, save_annotations
from match.matcher import match_clicks
from match.result import Clicks

GOOD = {"image_size": [1920, 1080], "fps": 59.94,
        "frames": [{"frame": 3, "clip": "a", "points": {"left_shoulder": [100, 200], "left_elbow": [110, 260]}}]}


def _write(tmp_path, doc, raw=None):
    path = tmp_path / "clicks.json"
    path.write_text(raw if raw is not None else json.dumps(doc))
    return path


def _with_points(points):
    return {**GOOD, "frames": [{"frame": 0, "points": points}]}


@pytest.mark.parametrize("doc,raw,needle", [
    (_with_points({"left_sholder": [1, 2]}), None, "did you mean 'left_shoulder'"),
    (_with_points({"left_elbow": [1920, 5]}), None, "outside the 1920x1080 image"),
    (_with_points({"left_elbow": [-3, 5]}), None, "outside"),
    (None, '{"image_size": [1920, 1080], "fps": 30, "frames": [{"frame": 0, "points": {"left_elbow": [NaN, 2]}}]}',
     "NaN"),
    (None, '{"image_size": [1920, 1080], "fps": 30, "frames": [', "not a valid JSON"),
    (None, "", "not a valid JSON"),
    (None, "[]", "expected a JSON object"),
    ({**GOOD, "frames": []}, None, "non-empty list"),
    ({**GOOD, "fps": 0}, None, "'fps' must be a positive number"),
    ({**GOOD, "focal_px": -5}, None, "'focal_px' must be a positive number"),
    ({**GOOD, "focal_px": "long"}, None, "'focal_px' must be a positive number"),
    ({**GOOD, "size": 3}, None, "unknown key 'size'"),
    (_with_points({"left_elbow": [1, 2, 0]}), None, "confidence must be positive"),
    (_with_points({"left_elbow": "here"}), None, "must be [x, y]"),
])
def test_bad_annotation_files_name_the_problem(tmp_path, doc, raw, needle):
    path = _write(tmp_path, doc, raw)
    with pytest.raises(InputError) as info:
        load_annotations(path)
    assert needle in str(info.value) and str(path) in str(info.value)


def test_missing_file_and_round_trip(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_annotations(tmp_path / "nope.json")
    notes = load_annotations(_write(tmp_path, GOOD))
    assert notes.fps == 59.94 and notes.frames[0].clip == "a" and notes.frames[0].clicks.frame == 3
    save_annotations(notes, tmp_path / "again.json")
    again = load_annotations(tmp_path / "again.json")
    assert again.frames[0].clicks.xy.tolist() == notes.frames[0].clicks.xy.tolist()


def test_fewer_than_three_usable_parts_is_an_input_error():
    notes = Annotations((1920, 1080), 30.0, (AnnotatedFrame(Clicks.from_dict(
        {"left_shoulder": (10, 10), "left_elbow": (20, 40), "left_hip": (30, 60), "left_knee": (30, 90)},
        (1920, 1080))),))
    with pytest.raises(InputError, match="2 usable parts, at least 3"):
        match_clicks(make_library(synthetic_motion()), notes.frames[0].clicks)

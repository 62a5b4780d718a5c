"""``mitori match``: the results file's shape, presets, pictures, and one-line errors without half-written output."""

from __future__ import annotations

import json

import pytest
from cli import mitori

from base.joints import COCO17, LIMB_JOINTS
from match.annotations import AnnotatedFrame, Annotations, save_annotations
from match.result import Clicks
from mitori.cli import main
from mitori.synthetic import batting_swing, body_proportions, broadcast_camera, squat
from teaching.teaching_set import TeachingSet


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    root = tmp_path_factory.mktemp("match_cli")
    body = body_proportions(1.75)
    swing, crouch = batting_swing(body, seed=0, name="swing"), squat(body, seed=0, name="squat")
    with TeachingSet(root / "set.h5", "w") as ts:
        ts.add_motion(swing)
        ts.add_motion(crouch)
    camera = broadcast_camera()
    rows = [COCO17.index(j) for j in LIMB_JOINTS]
    frames = tuple(AnnotatedFrame(Clicks(LIMB_JOINTS, camera.project(swing.xyz[k, rows])[0], camera.image_wh[0],
                                         frame=k), clip="c1") for k in (80, 84))
    notes = root / "clicks.json"
    save_annotations(Annotations(tuple(camera.image_wh[0]), 60.0, frames), notes)
    return root, notes


def test_results_file_has_the_documented_shape(inputs, tmp_path, capsys):
    root, notes = inputs
    out = tmp_path / "r.json"
    assert main(["match", str(root / "set.h5"), str(notes), "-o", str(out)]) == 0
    assert "clip c1 frame 80: motion swing frame 80" in capsys.readouterr().out
    doc = json.loads(out.read_text())
    entry = doc["frames"][0]
    assert {"clip", "query_frame", "motion", "teaching_frame", "score", "camera", "joints3d", "runner_up",
            "scores", "smoothed_scores"} <= set(entry)
    assert (doc["format"], doc["format_version"]) == ("mitori.match_results", 2)
    assert (entry["clip"], entry["query_frame"], entry["motion"], entry["teaching_frame"]) == ("c1", 80, "swing", 80)
    assert set(entry["joints3d"]) == set(COCO17) and len(entry["joints3d"]["left_shoulder"]) == 3
    assert doc["config"]["preset"] == "default" and doc["config"]["parts"] == 8
    assert doc["frames"][1]["teaching_frame"] == 84


def test_paper_preset_figures_and_set(inputs, tmp_path, capsys):
    root, notes = inputs
    out, figs = tmp_path / "p.json", tmp_path / "figs"
    assert main(["match", str(root / "set.h5"), str(notes), "-o", str(out), "--preset", "paper",
                 "--figures", str(figs), "--set", "match.smoothing=none"]) == 0
    doc = json.loads(out.read_text())
    assert (doc["config"]["preset"], doc["config"]["parts"], doc["config"]["residual"]) == ("paper", 4, "line")
    assert doc["config"]["smoothing"] == "none"                  # --set wins over the preset
    assert abs(doc["frames"][0]["teaching_frame"] - 80) <= 1
    names = sorted(p.name for p in figs.iterdir())
    assert names == sorted(f"c1_frame{k:06d}_{kind}.png" for k in (80, 84) for kind in ("clicks", "pose", "scores"))
    assert all((figs / n).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for n in names)


def _one_line(proc, code, needle):
    assert proc.returncode == code, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr and needle in lines[0], proc.stderr


def test_errors_are_one_line_and_leave_no_output(inputs, tmp_path):
    root, notes = inputs
    def run(*args):
        return mitori("match", *args)

    out = tmp_path / "x.json"
    _one_line(run(root / "set.h5", notes, "-o", out, "--set", "match.parts=5"), 2, "match.parts")
    usage = run(root / "set.h5", notes, "-o", out, "--preset", "nonsense")     # argparse: usage, then the error
    assert usage.returncode == 2 and "invalid choice" in usage.stderr and "Traceback" not in usage.stderr
    doc = json.loads(notes.read_text())
    doc["frames"][0]["points"] = {"left_shoulder": [1, 1], "left_elbow": [2, 9], "left_hip": [5, 30]}
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    _one_line(run(root / "set.h5", bad, "-o", out), 1, "usable parts")
    bad.write_text('{"image_size": [10, 10], "fps": 30, "frames": [')
    _one_line(run(root / "set.h5", bad, "-o", out), 1, "not a valid JSON")
    assert not out.exists()
    assert not list(tmp_path.glob(".x.json.*"))

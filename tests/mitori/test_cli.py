"""The CLI: help, exit codes, one-line errors without tracebacks, and the demo's known answers."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from rigs import make_rig

from mitori.cli import main


def _cli(*args, cwd=None):
    """Run ``mitori`` in a subprocess, as a user would."""
    return subprocess.run([sys.executable, "-m", "mitori", *map(str, args)], capture_output=True, text=True, cwd=cwd)


def _one_clean_error_line(proc, code, *needles):
    assert proc.returncode == code, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]


def test_help():
    proc = _cli("--help")
    assert proc.returncode == 0 and "demo" in proc.stdout and "triangulate" in proc.stdout
    for command in ("demo", "triangulate", "match"):
        proc = _cli(command, "--help")
        assert proc.returncode == 0 and "--set" in proc.stdout


def test_usage_error_exits_2():
    assert _cli("frobnicate").returncode == 2
    assert _cli().returncode == 2


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    assert main(["demo", "--out", str(out)]) == 0
    return out, json.loads((out / "summary.json").read_text())


def test_demo_known_answers(demo_run):
    # Measured on the default scene: mean 3D error 2.8 mm (1 px noise, 1 % gross outliers, robust DLT on the
    # calibrated rig); the query frame (mid-swing) is found within a frame. Bounds are the issue's.
    out, summary = demo_run
    assert summary["triangulation"]["mean_error_mm"] < 10.0
    assert summary["match"]["ok"] and summary["match"]["chosen_motion"] == "swing"
    assert summary["match"]["frame_error"] <= 3
    assert summary["teaching"]["motions"] == 2
    assert 0 < summary["teaching"]["frames"] <= summary["teaching"]["original_frames"]
    # a differently proportioned body: the chosen pose is close, not identical (measured 34 mm)
    assert summary["match"]["pa_mpjpe_mm"] < 60.0
    # calibrated from rendered ChArUco boards (blur, noise, lens distortion); measured 0.11 px, 0.07 %, 0.058 deg,
    # 3.4 mm worst camera against the true rig; bounds with ~2-3x room
    c = summary["calibration"]
    assert c["rms_px"] < 0.3 and c["focal_error_pct"] < 0.2 and c["rotation_error_deg"] < 0.15
    assert c["center_error_mm"] < 10.0
    for name in ("teaching.h5", "match/broadcast_clicks.json", "config.resolved.toml", "calibration.toml",
                 "calibration_report/report.json", "truth/calibration.toml"):
        assert (out / name).is_file()


def test_demo_is_deterministic(demo_run, tmp_path):
    out, summary = demo_run
    assert main(["demo", "--out", str(tmp_path)]) == 0
    again = json.loads((tmp_path / "summary.json").read_text())
    summary = dict(summary, elapsed_s=0)
    assert dict(again, elapsed_s=0) == summary
    assert (tmp_path / "match/broadcast_clicks.json").read_text().replace(str(tmp_path), "") == \
        (out / "match/broadcast_clicks.json").read_text().replace(str(out), "")
    np.testing.assert_array_equal(np.load(tmp_path / "motions/swing.npz")["xyz"],
                                  np.load(out / "motions/swing.npz")["xyz"])
    # provenance records file names and hashes, not directories: the teaching set is bit-identical
    assert (tmp_path / "teaching.h5").read_bytes() == (out / "teaching.h5").read_bytes()


def test_resolved_config_reproduces_the_run(demo_run, tmp_path):
    out, summary = demo_run
    proc = _cli("demo", "--out", tmp_path, "--config", out / "config.resolved.toml")
    assert proc.returncode == 0, proc.stderr
    assert json.loads((tmp_path / "summary.json").read_text())["match"] == summary["match"]


@pytest.mark.parametrize("text, needle", [
    ("[triangulate]\nmin_camera = 3\n", "did you mean 'triangulate.min_cameras'"),
    ("[match]\nparts = 'four'\n", "match.parts"),
    ("[match\n", "not a valid TOML file"),
])
def test_bad_run_config_exits_2(tmp_path, text, needle):
    path = tmp_path / "run.toml"
    path.write_text(text)
    _one_clean_error_line(_cli("demo", "--out", tmp_path / "o", "--config", path), 2, str(path), needle)
    assert not (tmp_path / "o").exists()


def test_bad_override_exits_2(tmp_path):
    _one_clean_error_line(_cli("demo", "--out", tmp_path, "--set", "match.prats=8"), 2, "did you mean 'match.parts'")


CALIB_EDITS = [
    (lambda s: s.replace('matrix = ', 'matrixx = ', 1), "[cam_0] is missing key 'matrix'"),
    (lambda s: s.replace("matrix = [", "matrix = [[0.0, 0.0, 0.0], ", 1), "[cam_0].matrix must have shape (3, 3)"),
    (lambda s: s.replace('translation = [', 'translation = ["x", ', 1), "[cam_0].translation must be numbers"),
]


@pytest.mark.parametrize("edit, needle", CALIB_EDITS)
def test_bad_calibration_exits_2(tmp_path, edit, needle):
    rig = make_rig(2)
    rig.save(tmp_path / "calib.toml")
    (tmp_path / "calib.toml").write_text(edit((tmp_path / "calib.toml").read_text()))
    tracks = tmp_path / "tracks.npz"
    np.savez(tracks, xy=np.zeros((2, 3, 1, 2)), joint_names=np.array(["nose"]),
             camera_names=np.array(rig.names), fps=60.0)
    proc = _cli("triangulate", "--calibration", tmp_path / "calib.toml", "--keypoints", tracks,
                "-o", tmp_path / "out.npz")
    _one_clean_error_line(proc, 2, str(tmp_path / "calib.toml"), needle)
    assert not (tmp_path / "out.npz").exists()


@pytest.mark.parametrize("content, needle", [
    (b"", "not a readable .npz archive"),
    (b"PK\x03\x04garbage", "not a readable .npz archive"),
    ("missing_xy", "missing array 'xy'"),
    ("wrong_shape", "Tracks2D.xy: expected shape"),
])
def test_bad_tracks_exit_1(tmp_path, content, needle):
    make_rig(2).save(tmp_path / "calib.toml")
    tracks = tmp_path / "tracks.npz"
    if content == "missing_xy":
        np.savez(tracks, joint_names=np.array(["nose"]), camera_names=np.array(["cam_0", "cam_1"]), fps=60.0)
    elif content == "wrong_shape":
        np.savez(tracks, xy=np.zeros((2, 3, 2)), joint_names=np.array(["nose"]),
                 camera_names=np.array(["cam_0", "cam_1"]), fps=60.0)
    else:
        tracks.write_bytes(content)
    proc = _cli("triangulate", "--calibration", tmp_path / "calib.toml", "--keypoints", tracks,
                "-o", tmp_path / "out.npz")
    _one_clean_error_line(proc, 1, str(tracks), needle)


def test_match_command_and_bad_annotations(demo_run, tmp_path):
    out, summary = demo_run
    proc = _cli("match", out / "teaching.h5", out / "inputs/broadcast_clicks.json", "-o", tmp_path / "r.json")
    assert proc.returncode == 0, proc.stderr
    assert f"motion swing frame {summary['match']['chosen_frame']}" in proc.stdout
    bad = tmp_path / "bad.json"
    doc = json.loads((out / "inputs/broadcast_clicks.json").read_text())
    doc["frames"][0]["points"]["left_sholder"] = doc["frames"][0]["points"].pop("left_shoulder")
    bad.write_text(json.dumps(doc))
    proc = _cli("match", out / "teaching.h5", bad, "-o", tmp_path / "r2.json")
    _one_clean_error_line(proc, 1, str(bad), "did you mean 'left_shoulder'")
    assert not (tmp_path / "r2.json").exists()
    junk = tmp_path / "junk.h5"
    junk.write_bytes(b"\x89HDF\r\n\x1a\n" + b"\0" * 20)
    _one_clean_error_line(_cli("match", junk, out / "inputs/broadcast_clicks.json", "-o", tmp_path / "r3.json"),
                          1, str(junk), "not a readable HDF5 file")


def test_changing_triangulate_reruns_downstream_but_not_calibrate(demo_run, capsys):
    # last in this module: it reruns steps in the shared demo folder
    out, _ = demo_run
    resolved = out / "config.resolved.toml"
    assert main(["run", str(resolved)]) == 0
    assert "0 of 11 steps ran" in capsys.readouterr().out  # 6 x detect, calibrate, 2 x triangulate, teach, match
    assert main(["run", str(resolved), "--set", "triangulate.min_cameras=3"]) == 0
    lines = capsys.readouterr().out.splitlines()
    ran = [line.split()[1] for line in lines if line.startswith("run ")]
    assert ran == ["triangulate:swing", "triangulate:squat", "teach", "match:broadcast_clicks"]
    assert any(line.startswith("skip") and "calibrate" in line for line in lines)

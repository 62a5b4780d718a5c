"""The CLI: help, exit codes, one-line errors without tracebacks (in-process, through ``main(argv)``)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from cli import mitori, one_clean_error_line
from rigs import make_rig

_cli = mitori
_one_clean_error_line = one_clean_error_line


def test_help_in_a_process_as_a_user_runs_it():
    """The one place the process boundary is the point: ``python -m mitori`` starts and exits 0."""
    proc = subprocess.run([sys.executable, "-m", "mitori", "--help"], capture_output=True, text=True)
    assert proc.returncode == 0 and "demo" in proc.stdout and "triangulate" in proc.stdout


def test_help():
    proc = _cli("--help")
    assert proc.returncode == 0 and "demo" in proc.stdout and "triangulate" in proc.stdout
    for command in ("demo", "triangulate", "match", "teach", "calibrate", "run", "init"):
        proc = _cli(command, "--help")
        assert proc.returncode == 0 and "usage: mitori" in proc.stdout


def test_usage_error_exits_2():
    assert _cli("frobnicate").returncode == 2
    assert _cli().returncode == 2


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

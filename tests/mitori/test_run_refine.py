"""``mitori run`` with ``[refine] enabled``: the rig refined from the subject between the tracks and triangulation.

A seeded synthetic session (4-camera ring, a 45-frame squat, 1 px noise) whose calibration has one camera knocked
by 3 deg / 5 cm: the refine step undoes the knock, triangulate uses the refined rig, the stamps cover it, and
degenerate input or a malformed table stops the run with one line.
"""

from __future__ import annotations

import json
import shutil

import pytest
from cli import mitori, one_clean_error_line

from capture.cameras.group import load_calibration
from capture.keypoints.tracks2d import save_tracks_npz
from mitori.synthetic import body_proportions, observe, ring_rig, squat
from triangulate.motion import Motion3D
from triangulate.selfcal import knocked_rig, rig_difference

SESSION = """
[run]
out_dir = "out"
workers = 1

[inputs]
calibration = "knocked.toml"

[[inputs.trials]]
name = "squat"
keypoints = "squat.npz"

[refine]
enabled = true
"""


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    """The session folder, run once: ``(folder, true rig, the run's stdout)``."""
    root = tmp_path_factory.mktemp("refine") / "session"
    root.mkdir()
    rig = ring_rig(4, seed=5)
    full = squat(body_proportions(1.75), seed=5)
    motion = Motion3D(full.xyz[::4], full.joint_names, 15.0, "squat")            # 45 frames, 17 joints
    save_tracks_npz(observe(rig, motion, noise_px=1.0, seed=5), root / "squat.npz")
    knocked_rig(rig, (2,), 3.0, 0.05, seed=1).save(root / "knocked.toml")
    (root / "session.toml").write_text(SESSION)
    proc = mitori("run", root / "session.toml")
    assert proc.returncode == 0, proc.stderr
    return root, rig, proc.stdout


def _ran(out: str) -> list[str]:
    return [line.split()[1] for line in out.splitlines() if line.startswith("run ")]


def _copy(session, tmp_path):
    shutil.copytree(session[0], tmp_path / "s")
    return tmp_path / "s" / "session.toml"


def test_refine_recovers_the_knocked_camera(session):
    root, rig, out = session
    assert _ran(out) == ["refine", "triangulate:squat", "teach"]
    assert "rotation deg" in out and "before px" in out and "median reprojection error" in out
    knocked = load_calibration(root / "knocked.toml")
    rot0, moved0, _ = rig_difference(rig, knocked)
    assert rot0.max() > 1.5 and moved0.max() > 30                      # the knock shows after alignment
    rot, moved, scale = rig_difference(rig, load_calibration(root / "out/refine/calibration.toml"))
    # 45 frames, 1 px noise: measured 0.12 deg / 6.2 mm / 0.23 % (worst camera); over seeds 0-5 of this scene
    # 0.05-0.12 deg, 2.3-6.9 mm, 0.23-0.24 % (tests/triangulate/test_selfcal.py holds the 0.1 deg / 3 mm
    # floor, on 180 frames)
    assert rot.max() < 0.2 and moved.max() < 10.0 and abs(scale - 1) < 0.005
    report = json.loads((root / "out/refine/report.json").read_text())
    assert report["ok"] and [c["name"] for c in report["cameras"]] == list(rig.names)
    assert report["cameras"][2]["rotation_change_deg"] > 1.5 and "seconds" not in report
    # triangulate read the refined rig, and reprojects at the noise level with it
    stamp = json.loads((root / "out/.stamps/triangulate__squat.json").read_text())
    assert "out/refine/calibration.toml" in stamp["inputs"] and "knocked.toml" not in stamp["inputs"]
    quality = json.loads((root / "out/motions/squat.json").read_text())
    assert quality["mean_reproj_error_px"] < 2.0                       # measured 1.3 px (knocked rig: 20 px)


def test_stamps_cover_the_refine_step(session, tmp_path):
    cfg = _copy(session, tmp_path)
    out = cfg.parent / "out"
    names = ("refine/calibration.toml", "refine/report.json", "motions/squat.npz")
    first = {p: (out / p).read_bytes() for p in names}
    assert _ran(mitori("run", cfg).stdout) == []                                 # unchanged: nothing runs
    later = ["--set", "triangulate.min_cameras=3"]
    assert _ran(mitori("run", cfg, *later).stdout) == ["triangulate:squat", "teach"]   # refine is upstream of it
    changed = later + ["--set", "refine.frames=0:20"]                            # 20 frames: a cheaper refine
    proc = mitori("run", cfg, *changed)
    assert _ran(proc.stdout) == ["refine", "triangulate:squat", "teach"] and "[refine] config changed" in proc.stdout
    assert "rotation deg" in proc.stdout                                         # its table, as it ran
    refined = {p: (out / p).read_bytes() for p in names}
    assert all(refined[p] != first[p] for p in names)
    assert _ran(mitori("run", cfg, *changed, "--from", "refine").stdout) == ["refine", "triangulate:squat", "teach"]
    for name, data in refined.items():
        assert (out / name).read_bytes() == data, name                          # same config, same bytes


def test_dry_run_lists_and_checks_the_refine_step(session, tmp_path):
    cfg = _copy(session, tmp_path)
    shutil.rmtree(cfg.parent / "out")
    proc = mitori("run", cfg, "--dry-run")
    assert _ran(proc.stdout) == ["refine", "triangulate:squat", "teach"] and not (cfg.parent / "out").exists()
    one_clean_error_line(mitori("run", cfg, "--dry-run", "--set", "refine.trials=['swing']"), 2,
                         "refine.trials", "'swing'")
    one_clean_error_line(mitori("run", cfg, "--dry-run", "--set", "refine.frames=9:3"), 2, "refine.frames")
    assert _ran(mitori("run", cfg, "--dry-run", "--set", "refine.enabled=false").stdout) == [
        "triangulate:squat", "teach"]


@pytest.mark.parametrize("override, needle", [
    ("refine.frames=0:5", "too few frames"),                            # 5 frames, at least 10 needed
    ("refine.min_motion_mm=5000", "too little motion"),                 # a squat moves ~0.1-0.2 m, not 5 m
])
def test_degenerate_input_fails_the_run(session, tmp_path, override, needle):
    cfg = _copy(session, tmp_path)
    stamp = cfg.parent / "out/.stamps/refine.json"
    before = stamp.read_bytes()
    proc = mitori("run", cfg, "--set", override)
    one_clean_error_line(proc, 1, "refine:", needle)
    assert stamp.read_bytes() == before                     # the earlier stamp stays; the failed run wrote none
    assert _ran(mitori("run", cfg, "--dry-run", "--set", override).stdout)[0] == "refine"  # so it is retried


def test_max_frames_spreads_the_frames_and_says_so(session, tmp_path, caplog):
    cfg = _copy(session, tmp_path)
    proc = mitori("run", cfg, "--set", "refine.max_frames=5")       # 5 of the 45 frames: then too few
    assert "refining from 5 of the 45 frames" in caplog.text and "refine.max_frames" in caplog.text
    one_clean_error_line(proc, 1, "too few frames", "5 frames")


@pytest.mark.parametrize("table, needle", [
    ('enabled = "yes"', "refine.enabled"),
    ('enabled = true\nsolver = "ceres"', "refine.solver"),
    ("enabled = true\nrobust_scale_px = -1", "refine.robust_scale_px"),
    ("enabled = true\nenable = true", "did you mean 'refine.enabled'"),
    ('enabled = true\nframes = "50"', "refine.frames"),
])
def test_malformed_refine_table_is_exit_2(session, tmp_path, table, needle):
    cfg = _copy(session, tmp_path)
    cfg.write_text(SESSION.replace("enabled = true", table))
    one_clean_error_line(mitori("run", cfg, "--dry-run"), 2, needle, "session.toml")

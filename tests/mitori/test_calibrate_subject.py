"""``mitori calibrate refine|people``: in-process, on a seeded synthetic rig; malformed inputs exit 1/2 in one line."""

from __future__ import annotations

import json

import pytest
from cli import mitori, one_clean_error_line

from capture.cameras.group import load_calibration
from capture.keypoints.tracks2d import save_tracks_npz
from mitori.synthetic import body_proportions, observe, ring_rig, squat
from triangulate.motion import Motion3D
from triangulate.selfcal import knocked_rig, rig_difference


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    out = tmp_path_factory.mktemp("subject")
    rig = ring_rig(4, seed=5)
    body = body_proportions(1.75)
    full = squat(body, seed=5)
    motion = Motion3D(full.xyz[::4], full.joint_names, 15.0, "squat")       # 45 frames
    save_tracks_npz(observe(rig, motion, noise_px=1.0, seed=5), out / "tracks.npz")
    knocked_rig(rig, (0, 2), 3.0, 0.05, seed=1).save(out / "knocked.toml")
    return out, rig, body


def test_refine_writes_the_refined_rig_and_report(scene, tmp_path):
    out, rig, _ = scene
    proc = mitori("calibrate", "refine", out / "knocked.toml", "--keypoints", out / "tracks.npz",
                  "-o", tmp_path / "refined.toml", "--report", tmp_path / "report")
    assert proc.returncode == 0, proc.stderr
    assert "before px" in proc.stdout and "wrote" in proc.stdout
    rot, moved, scale = rig_difference(rig, load_calibration(tmp_path / "refined.toml"))
    # 45 frames here (the 0.1 deg / 3 mm floor is tests/triangulate/test_selfcal.py's, on 60): measured 0.12 deg
    assert rot.max() < 0.25 and moved.max() < 10.0 and abs(scale - 1) < 0.01   # and 6.2 mm
    report = json.loads((tmp_path / "report" / "report.json").read_text())
    assert report["ok"] and len(report["cameras"]) == 4
    assert report["cameras"][0]["rotation_change_deg"] > 1.0


def test_people_builds_a_rig(scene, tmp_path):
    out, rig, body = scene
    proc = mitori("calibrate", "people", "--intrinsics", out / "knocked.toml", "--keypoints", out / "tracks.npz",
                  "--subject-height", body.stature, "-o", tmp_path / "people.toml")
    assert proc.returncode == 0, proc.stderr
    rot, _, scale = rig_difference(rig, load_calibration(tmp_path / "people.toml"))
    assert rot.max() < 0.3 and abs(scale - 1) < 0.01      # measured: 0.04 deg, 0.1 %


@pytest.mark.parametrize("args, code, needle", [
    (["calibrate", "refine", "{out}/missing.toml", "--keypoints", "{out}/tracks.npz", "-o", "{tmp}/r.toml"], 2,
     "calibration file not found"),
    (["calibrate", "refine", "{out}/knocked.toml", "--keypoints", "{out}/tracks.npz", "--frames", "9:3", "-o",
      "{tmp}/r.toml"], 2, "--frames"),
    (["calibrate", "refine", "{out}/knocked.toml", "--keypoints", "{out}/tracks.npz", "--frames", "0:5", "-o",
      "{tmp}/r.toml"], 1, "too few frames"),
    (["calibrate", "refine", "{out}/knocked.toml", "--keypoints", "{out}/broken.npz", "-o", "{tmp}/r.toml"], 1,
     "broken.npz"),
    (["calibrate", "people", "--intrinsics", "{out}/knocked.toml", "--keypoints", "{out}/tracks.npz",
      "--subject-height", "0", "-o", "{tmp}/r.toml"], 1, "height"),
])
def test_malformed_inputs(scene, tmp_path, args, code, needle):
    out = scene[0]
    (out / "broken.npz").write_bytes(b"not a zip file")
    proc = mitori(*[a.format(out=out, tmp=tmp_path) for a in args])
    one_clean_error_line(proc, code, needle)
    assert not (tmp_path / "r.toml").exists()

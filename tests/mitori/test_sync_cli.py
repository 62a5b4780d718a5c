"""``mitori sync`` and ``mitori triangulate --offsets``: end to end, frame rates, exit codes, clean errors."""

from __future__ import annotations

import json

import numpy as np
import pytest
from cli import mitori as _cli
from cli import one_clean_error_line as _one_line
from sync_scene import filmed

from triangulate.motion import load_motion_npz

TRUTH = [0.0, 7.0, -4.0, 3.0]                                          # whole frames: undone exactly


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    """Per-camera plain NPZ keypoint files of cameras that started at different frames, and the rig."""
    out = tmp_path_factory.mktemp("sync")
    rig, tracks, _ = filmed(TRUTH, seed=6, noise_px=0.5)
    rig.save(out / "calib.toml")
    sources = []
    for c, name in enumerate(rig.names):
        np.savez(out / f"{name}.npz", xy=tracks.xy[c], score=tracks.score[c], joint_names=np.array(tracks.joint_names))
        sources.append(f"{name}={out / f'{name}.npz'}")
    return out, rig, tracks, sources


def test_sync_then_triangulate_with_offsets(session):
    out, rig, tracks, sources = session
    proc = _cli("sync", "--calibration", out / "calib.toml", "--keypoints", *sources, "--fps", "60",
                "-o", out / "offsets.json")
    assert proc.returncode == 0, proc.stderr
    assert "cam_1" in proc.stdout and "(reference)" in proc.stdout and "AMBIGUOUS" not in proc.stdout
    doc = json.loads((out / "offsets.json").read_text())
    got = [cam["offset_frames"] for cam in doc["cameras"]]
    np.testing.assert_allclose(got, TRUTH, atol=0.1)                   # measured: within 0.014 frames
    for offsets, name in ((None, "raw"), (out / "offsets.json", "synced")):
        extra = ["--offsets", offsets] if offsets else []
        proc = _cli("triangulate", "--calibration", out / "calib.toml", "--keypoints", *sources, "--fps", "60",
                    *extra, "-o", out / f"{name}.npz")
        assert proc.returncode == 0, proc.stderr
    raw, synced = (json.loads((out / f"{n}.json").read_text()) for n in ("raw", "synced"))
    # unsynchronised cameras disagree by many pixels; synchronised ones by the noise
    assert raw["mean_reproj_error_px"] > 3 * synced["mean_reproj_error_px"]      # measured: 2.66 vs 0.48 px
    assert synced["mean_reproj_error_px"] < 1.0
    assert load_motion_npz(out / "synced.npz").fps == 60.0


def test_frame_rate_per_camera(session, tmp_path):
    out, rig, tracks, sources = session
    proc = _cli("sync", "--calibration", out / "calib.toml", "--keypoints", *sources, "--max-offset-frames", 8,
                "--fps", "cam_0=60", "cam_1=60", "--fps", "cam_2=60", "cam_3=120", "-o", tmp_path / "o.json")
    assert proc.returncode == 0, proc.stderr
    cam3 = json.loads((tmp_path / "o.json").read_text())["cameras"][3]
    assert cam3["fps"] == 120.0 and cam3["offset_frames"] == pytest.approx(2 * cam3["offset_s"] * 60, abs=1e-4)


@pytest.mark.parametrize("fps", [["0"], ["abc"], ["inf"], ["cam_0=60", "60"], ["cam_0=-1"], ["cam_0=nan"]])
def test_bad_frame_rates_exit_2(session, tmp_path, fps):
    out, _, _, sources = session
    _one_line(_cli("sync", "--calibration", out / "calib.toml", "--keypoints", *sources, "--fps", *fps,
                   "-o", tmp_path / "o.json"), 2, "--fps")
    assert not (tmp_path / "o.json").exists()


@pytest.mark.parametrize("value, message", [("inf", "finite number"), ("1e9", "less than or equal to 1000"),
                                            ("0", "greater than 0")])
def test_bad_search_range_exits_2(session, tmp_path, value, message):
    out, _, _, sources = session
    _one_line(_cli("sync", "--calibration", out / "calib.toml", "--keypoints", *sources, "--fps", "60",
                   "--max-offset-frames", value, "-o", tmp_path / "o.json"), 2, "max_offset_frames", message)
    assert not (tmp_path / "o.json").exists()


def test_errors_are_one_line(session, tmp_path):
    out, _, _, sources = session
    _one_line(_cli("sync", "--calibration", tmp_path / "none.toml", "--keypoints", *sources, "-o",
                   tmp_path / "o.json"), 2, "calibration file not found")
    _one_line(_cli("sync", "--calibration", out / "calib.toml", "--keypoints", *sources, "--fps", "60",
                   "--reference", "cam_9", "-o", tmp_path / "o.json"), 1, "reference camera 'cam_9'")
    bad = tmp_path / "bad.json"
    bad.write_text('{"cameras": [{"name": "cam_0", "offset_s": 0.0}]}')
    _one_line(_cli("triangulate", "--calibration", out / "calib.toml", "--keypoints", *sources, "--offsets", bad,
                   "-o", tmp_path / "m.npz"), 1, str(bad), "no offset for cameras ['cam_1', 'cam_2', 'cam_3']")
    bad.write_text("{")
    _one_line(_cli("triangulate", "--calibration", out / "calib.toml", "--keypoints", *sources, "--offsets", bad,
                   "-o", tmp_path / "m.npz"), 1, str(bad), "not a valid JSON file")
    assert not (tmp_path / "m.npz").exists() and not (tmp_path / "o.json").exists()


def test_help():
    proc = _cli("sync", "--help")
    assert proc.returncode == 0 and "offsets.json" in proc.stdout and "--fps" in proc.stdout
    assert "--offsets" in _cli("triangulate", "--help").stdout


def test_repeated_keypoints_flags_add_up(session, tmp_path):
    """README writes ``--keypoints A --keypoints B``; argparse used to keep only the last one, silently."""
    out, _, _, sources = session
    proc = _cli("triangulate", "--calibration", out / "calib.toml", *[a for s in sources for a in ("--keypoints", s)],
                "--fps", "60", "-o", tmp_path / "m.npz")
    assert proc.returncode == 0, proc.stderr
    assert json.loads((tmp_path / "m.json").read_text())["camera_names"] == ["cam_0", "cam_1", "cam_2", "cam_3"]

"""``mitori triangulate``: per-camera keypoint sources, the tracks NPZ, exit codes, no half-written output."""

from __future__ import annotations

import json

import numpy as np
import pytest
from cli import mitori

from capture.keypoints.tracks2d import save_tracks_npz
from mitori.synthetic import batting_swing, body_proportions, observe, ring_rig
from triangulate.motion import Motion3D


def _cli(*args):
    """``mitori triangulate ARGS...``, in-process."""
    return mitori("triangulate", *args)


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    out = tmp_path_factory.mktemp("tri")
    rig = ring_rig(4, seed=0)
    full = batting_swing(body_proportions(1.75), seed=0)                # 60 fps; 40 frames of the load and stride
    motion = Motion3D(full.xyz[40:80], full.joint_names, full.fps, "swing")
    tracks = observe(rig, motion, noise_px=1.0, outlier_rate=0.02, seed=1)
    rig.save(out / "calib.toml")
    save_tracks_npz(tracks, out / "tracks.npz")
    for c, name in enumerate(rig.names):                          # one plain CSV per camera
        header = ["frame"] + [f"{j}_{k}" for j in tracks.joint_names for k in ("x", "y", "score")]
        rows = [",".join(header)]
        for f in range(tracks.n_frames):
            cells = [str(f)]
            for j in range(len(tracks.joint_names)):
                x, y = tracks.xy[c, f, j]
                cells += ["" if np.isnan(x) else f"{x:.6f}", "" if np.isnan(y) else f"{y:.6f}",
                          f"{tracks.score[c, f, j]:.4f}"]
            rows.append(",".join(cells))
        (out / f"{name}.csv").write_text("\n".join(rows) + "\n")
    return out, rig, motion


def test_tracks_npz_and_per_camera_sources_agree(scene, tmp_path):
    out, rig, motion = scene
    assert _cli("--calibration", out / "calib.toml", "--keypoints", out / "tracks.npz", "-o", tmp_path / "a.npz",
                "--fps", 60, "--no-smooth").returncode == 0
    named = [f"{n}={out / f'{n}.csv'}" for n in reversed(rig.names)]
    proc = _cli("--calibration", out / "calib.toml", "--keypoints", *named, "-o", tmp_path / "b.npz", "--fps", 60,
                "--smooth")
    assert proc.returncode == 0, proc.stderr
    a, b = np.load(tmp_path / "a.npz"), np.load(tmp_path / "b.npz")
    err_a = np.nanmean(np.linalg.norm(a["xyz"] - motion.xyz, axis=-1))
    err_b = np.nanmean(np.linalg.norm(b["xyz"] - motion.xyz, axis=-1))
    assert err_a < 0.005 and err_b < err_a            # robust: measured ~3 mm; smoothed: lower
    report = json.loads((tmp_path / "b.json").read_text())
    assert report["config"]["smooth"] is True and report["mean_reproj_error_px"] < 3
    assert a["uncertainty_mm"].shape == a["xyz"].shape[:2] and a["reproj_error_px"].shape[0] == 4
    proc = _cli("--calibration", out / "calib.toml", "--keypoints", *[out / f"{n}.csv" for n in rig.names],
                "-o", tmp_path / "c.npz", "--no-robust")
    assert proc.returncode == 0, proc.stderr


def _one_line(proc, code, needle):
    assert proc.returncode == code, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr and needle in lines[0], proc.stderr


def test_errors_exit_codes_and_no_output(scene, tmp_path):
    out, rig, _ = scene
    target = tmp_path / "m.npz"
    _one_line(_cli("--calibration", tmp_path / "none.toml", "--keypoints", out / "tracks.npz", "-o", target),
              2, "calibration file not found")
    _one_line(_cli("--calibration", out / "calib.toml", "--keypoints", out / "tracks.npz", "-o", target,
                   "--layout", "BODY_99"), 2, "unknown keypoint layout")
    _one_line(_cli("--calibration", out / "calib.toml", "--keypoints", f"cam_0={out / 'cam_0.csv'}",
                   out / "cam_1.csv", "-o", target), 2, "name every source")
    bad = tmp_path / "bad.csv"
    bad.write_text("frame,nose_x,nose_y\n0,1\n")
    _one_line(_cli("--calibration", out / "calib.toml", "--keypoints", bad, bad.with_name("x.csv"), "-o", target),
              1, str(bad))
    _one_line(_cli("--calibration", out / "calib.toml", "--keypoints", *[out / f"{n}.csv" for n in rig.names],
                   out / "cam_0.csv", "-o", target), 1, "5 keypoint sources but the calibration has 4")
    assert not target.exists() and not list(tmp_path.glob(".m.npz*"))


def test_motion_formats_by_suffix(scene, tmp_path):
    out, _, motion = scene
    proc = _cli("--calibration", out / "calib.toml", "--keypoints", out / "tracks.npz", "-o", tmp_path / "m.trc")
    assert proc.returncode == 0, proc.stderr
    from triangulate.formats import read_motion

    back = read_motion(tmp_path / "m.trc")
    assert back.xyz.shape == motion.xyz.shape

"""Sessions that read a lab's own files: OpenPose folders per camera with layout and fps, run end to end; the
layout told apart by the data; a copied session folder reruns nothing; missing inputs exit 2 naming the key."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from mitori.cli import main
from teaching.teaching_set import TeachingSet
from triangulate.motion import load_motion_npz

DATA = Path(__file__).resolve().parents[1] / "data"
CAMERAS = "\n".join(f'cam_0{k} = "pose/cam{k}_json"' for k in range(1, 5))
SESSION = f"""
[run]
out_dir = "out"
workers = 1
figures = false

[inputs]
calibration = "calibration/Calib.qca.txt"

[[inputs.trials]]
name = "given"
layout = "BODY_25B"
fps = 60.0
[inputs.trials.cameras]
{CAMERAS}

[[inputs.trials]]
name = "told"        # no layout: BODY_25B told apart by the data; fps per camera
[inputs.trials.cameras]
cam_01 = {{path = "pose/cam1_json", fps = 60.0}}
cam_02 = {{path = "pose/cam2_json", fps = 60.0}}
cam_03 = {{path = "pose/cam3_json", fps = 60.0, format = "openpose"}}
cam_04 = {{path = "pose/cam4_json", fps = 60.0, layout = "BODY_25B"}}
"""


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    """A session folder as a lab has it: the calibration and one OpenPose folder per camera; run once."""
    root = tmp_path_factory.mktemp("lab") / "session"
    shutil.copytree(DATA / "pose2sim_openpose", root / "pose", ignore=shutil.ignore_patterns("*.md", "LICENSE"))
    (root / "calibration").mkdir()
    shutil.copy(DATA / "pose2sim_qualisys" / "Calib.qca.txt", root / "calibration")
    (root / "session.toml").write_text(SESSION)
    assert main(["run", str(root / "session.toml")]) == 0
    return root


def _ran(out: str) -> list[str]:
    return [line.split()[1] for line in out.splitlines() if line.startswith("run ")]


def test_openpose_session_runs_end_to_end(session):
    out = session / "out"
    given, told = (load_motion_npz(out / "motions" / f"{n}.npz") for n in ("given", "told"))
    assert given.fps == 60.0 and given.xyz.shape[0] == 10
    assert "head_top" in given.joint_names and "pelvis" not in given.joint_names        # BODY_25B's names
    assert told.joint_names == given.joint_names
    np.testing.assert_array_equal(told.xyz, given.xyz)                                  # the same reading
    knee = given.xyz[:, given.joint_names.index("right_knee")]
    ankle = given.xyz[:, given.joint_names.index("right_ankle")]
    shin = np.linalg.norm(knee - ankle, axis=-1)
    # a shin, not a forearm or a wrist-to-knee span: measured 0.40-0.41 m on these frames
    assert np.all((shin > 0.33) & (shin < 0.48)), shin
    with TeachingSet(out / "teaching.h5") as ts:
        assert sorted(ts.motion_names) == ["given", "told"]


def test_copied_session_reruns_nothing(session, tmp_path, capsys):
    copy = tmp_path / "elsewhere" / "copied"
    shutil.copytree(session, copy)
    capsys.readouterr()
    assert main(["run", str(copy / "session.toml")]) == 0
    out = capsys.readouterr().out
    assert _ran(out) == [] and "0 of 5 steps ran" in out, out
    (copy / "pose/cam2_json/cam02.0041.json").write_text((copy / "pose/cam2_json/cam02.0040.json").read_text())
    assert main(["run", str(copy / "session.toml"), "--dry-run"]) == 0
    assert _ran(capsys.readouterr().out) == ["tracks:given", "triangulate:given", "tracks:told",
                                              "triangulate:told", "teach"]


def test_missing_inputs_exit_2_naming_the_key(session, tmp_path, capsys):
    cfg = tmp_path / "s.toml"
    for text, key in [
        (SESSION.replace('cam_02 = {path = "pose/cam2_json"', 'cam_02 = {path = "pose/nowhere"'),
         "inputs.trials.1.cameras.cam_02.path"),
        (SESSION.replace("calibration/Calib.qca.txt", "calibration/none.qca"), "inputs.calibration"),
        (SESSION.replace('cam_03 = {path = "pose/cam3_json"', 'cam_03 = {path = "calibration/Calib.qca.txt"'),
         "inputs.trials.1.cameras.cam_03.path"),
    ]:
        cfg.write_text(text.replace("[inputs]\n", f'[inputs]\nfolder = "{session}"\n'))
        assert main(["run", str(cfg)]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"mitori: error: {cfg}: {key}: ") and err.count("\n") == 1, err
    cfg.write_text(SESSION.replace("[inputs]\n", f'[inputs]\nfolder = "{tmp_path / "nowhere"}"\n'))
    assert main(["run", str(cfg)]) == 2
    assert "inputs.folder: the session folder" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


SYNCED = [0.0, 5.0, -3.0, 2.0]     # reference (60 fps) frames each camera started late (+) or early (-)


@pytest.fixture(scope="module")
def filmed_session(tmp_path_factory):
    """Per-camera plain NPZ files (no fps recorded) of cameras that started at different moments, cam_3 at
    120 fps; the calibration beside them."""
    from sync_scene import filmed

    root = tmp_path_factory.mktemp("filmed")
    rig, tracks, _ = filmed(SYNCED, fps=[60.0, 60.0, 60.0, 120.0], seed=6, noise_px=0.5, duration_s=1.0)
    rig.save(root / "calib.toml")
    for c, name in enumerate(rig.names):
        rows = np.flatnonzero(np.isfinite(tracks.xy[c]).any((-1, -2)))
        np.savez(root / f"{name}.npz", xy=tracks.xy[c, :rows[-1] + 1], score=tracks.score[c, :rows[-1] + 1],
                 joint_names=np.array(tracks.joint_names))
    cameras = ", ".join(f'{n} = "{n}.npz"' for n in rig.names[:3]) + f', {rig.names[3]} = {{path = '
    cameras += f'"{rig.names[3]}.npz", fps = 120.0}}'
    text = (f'[run]\nout_dir = "out"\nworkers = 1\n[inputs]\ncalibration = "calib.toml"\n[[inputs.trials]]\n'
            f'name = "swing"\nfps = 60.0\nsync = true\ncameras = {{{cameras}}}\n[sync]\nmax_offset_frames = 6.0\n')
    (root / "session.toml").write_text(text)
    return root, rig


def test_sync_step_aligns_cameras_at_different_rates(filmed_session, capsys):
    root, rig = filmed_session
    assert main(["run", str(root / "session.toml")]) == 0
    assert _ran(capsys.readouterr().out) == ["tracks:swing", "sync:swing", "triangulate:swing", "teach"]
    doc = json.loads((root / "out/sync/swing.json").read_text())
    assert [c["fps"] for c in doc["cameras"]] == [60.0, 60.0, 60.0, 120.0]
    # offsets in seconds (cam_3's frames are half as long); measured within 0.01 reference frames
    np.testing.assert_allclose([60 * c["offset_s"] for c in doc["cameras"]], SYNCED, atol=0.1)
    report = json.loads((root / "out/motions/swing.json").read_text())
    assert report["mean_reproj_error_px"] < 1.0                 # measured 0.5 px: synchronised to the noise


def test_different_rates_without_sync_is_an_error(filmed_session, tmp_path, capsys):
    root, _ = filmed_session
    cfg = tmp_path / "s.toml"
    cfg.write_text((root / "session.toml").read_text().replace("sync = true", "sync = false")
                   .replace('[inputs]\n', f'[inputs]\nfolder = "{root}"\n'))
    assert main(["run", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert "different frame rates (cam_0 60, cam_1 60, cam_2 60, cam_3 120); set sync = true" in err
    assert err.count("\n") == 1


def test_missing_fps_is_a_warning_naming_the_default(filmed_session, tmp_path, caplog):
    root, rig = filmed_session
    cfg = tmp_path / "s.toml"
    cameras = ", ".join(f'{n} = "{n}.npz"' for n in rig.names[:3])
    cfg.write_text(f'[run]\nout_dir = "out"\nworkers = 1\n[inputs]\nfolder = "{root}"\ncalibration = "calib.toml"\n'
                   f'[[inputs.trials]]\nname = "swing"\ncameras = {{{cameras}}}\n')
    with caplog.at_level("WARNING"):
        assert main(["run", str(cfg)]) == 0
    warned = [r.getMessage() for r in caplog.records if "no frame rate" in r.getMessage()]
    assert len(warned) == 3 and "cam_0" in warned[0] and "assuming 30 fps" in warned[0]
    assert load_motion_npz(tmp_path / "out/motions/swing.npz").fps == 30.0


def test_videos_are_detected_then_triangulated(tmp_path, capsys):
    """A trial of videos: detect (a backend that returns the exact projections of a known swing) -> tracks ->
    triangulate -> teach; the motion is the swing."""
    from session_footage import scene, write_videos

    rig, swing = scene()
    rig.save(tmp_path / "calib.toml")
    (tmp_path / "videos").mkdir()
    videos = write_videos(tmp_path / "videos")
    cameras = ", ".join(f'{v.stem} = "videos/{v.name}"' for v in videos)
    (tmp_path / "s.toml").write_text(
        f'[run]\nout_dir = "out"\nworkers = 1\n[inputs]\ncalibration = "calib.toml"\n[[inputs.trials]]\n'
        f'name = "swing"\ncameras = {{{cameras}}}\n[detect]\nbackend = "session_footage:projected"\n'
        'contact_sheet = false\n[teach]\ndedup_threshold_mm = 0.0\n')
    assert main(["run", str(tmp_path / "s.toml")]) == 0
    ran = _ran(capsys.readouterr().out)
    assert ran == [f"detect:swing/{n}" for n in rig.names] + ["tracks:swing", "triangulate:swing", "teach"]
    motion = load_motion_npz(tmp_path / "out/motions/swing.npz")
    assert motion.fps == 30.0 and motion.n_frames == 12                  # the container's rate: no warning
    idx = [motion.joint_names.index(j) for j in swing.joint_names]
    # exact projections stored as float32 pixels: measured 0.0002 mm
    np.testing.assert_allclose(motion.xyz[:, idx], swing.xyz[:12], atol=1e-3)


def test_cli_triangulate_tells_the_layout_apart_too(tmp_path, capsys):
    """mitori triangulate without --layout reads the BODY_25B JSON as BODY_25B (it read it as BODY_25 before,
    naming a wrist "right_knee"); data that cannot tell is one error line naming both layouts, exit 1."""
    keypoints = [f"cam_0{k}={DATA / 'pose2sim_openpose' / f'cam{k}_json'}" for k in range(1, 5)]
    calibration = DATA / "pose2sim_qualisys" / "Calib.qca.txt"
    assert main(["triangulate", "--calibration", str(calibration), "--keypoints", *keypoints, "--fps", "60",
                 "-o", str(tmp_path / "m.npz")]) == 0
    motion = load_motion_npz(tmp_path / "m.npz")
    assert "head_top" in motion.joint_names and "pelvis" not in motion.joint_names
    noise = tmp_path / "noise"
    noise.mkdir()
    rng = np.random.default_rng(3)
    for k in range(3):
        values = np.column_stack([rng.uniform(0, 1000, (25, 2)), np.full(25, 0.9)]).ravel().tolist()
        (noise / f"n_{k:04d}.json").write_text(json.dumps({"people": [{"pose_keypoints_2d": values}]}))
    capsys.readouterr()
    assert main(["triangulate", "--calibration", str(calibration), "--keypoints", f"cam_01={noise}",
                 f"cam_02={noise}", "--fps", "60", "-o", str(tmp_path / "n.npz")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "could be BODY_25 or BODY_25B" in err and str(noise) in err, err
    assert not (tmp_path / "n.npz").exists()

"""Sessions that read a lab's own files: OpenPose folders per camera with layout and fps, run end to end; the
layout told apart by the data; a copied session folder reruns nothing; missing inputs exit 2 naming the key."""

from __future__ import annotations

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
    assert not (tmp_path / "out").exists()

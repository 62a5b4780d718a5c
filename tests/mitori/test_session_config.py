"""Session configs: per-camera trial sources, and every malformed one exits 2 with one line naming file and key.

Issue 16 defects 2 (two annotation files with one stem shared one result) and 6 (names used as paths could
leave out_dir) are refused here, before any work.
"""

from __future__ import annotations

import pytest

from mitori.cli import main
from mitori.config import load_config

_OK = '[[inputs.trials]]\nname = "t"\ncameras = {cam_01 = "a/", cam_02 = {path = "b.json", layout = "coco17"}}\n'


def test_trial_cameras_take_a_path_or_a_table(tmp_path):
    cfg = tmp_path / "s.toml"
    cfg.write_text(_OK + 'fps = 60\nsync = true\n')
    trial = load_config(cfg).inputs.trials[0]
    assert trial.cameras["cam_01"].path == "a/" and trial.cameras["cam_01"].format == "auto"
    assert trial.cameras["cam_02"].layout == "coco17" and trial.fps == 60.0 and trial.sync


@pytest.mark.parametrize("text, key, problem", [
    # wrong types, bad keys, NaN fps, unknown layouts, half-given trials
    (_OK + "fps = nan\n", "inputs.trials.0.fps", "finite number"),
    (_OK + "fps = -60\n", "inputs.trials.0.fps", "greater than 0"),
    (_OK + 'fps = "60"\n', "inputs.trials.0.fps", "valid number"),
    ('[[inputs.trials]]\nname = "t"\ncameras = {c = {path = "a", fps = nan}}\n', "inputs.trials.0.cameras.c.fps",
     "finite number"),
    ('[[inputs.trials]]\nname = "t"\ncameras = {c = {pth = "a"}}\n', "inputs.trials.0.cameras.c.pth", "unknown key"),
    ('[[inputs.trials]]\nname = "t"\ncameras = {c = 5}\n', "inputs.trials.0.cameras.c", "valid dictionary"),
    ('[[inputs.trials]]\nname = "t"\ncameras = {c = {path = "a", format = "mp4"}}\n',
     "inputs.trials.0.cameras.c.format", "Input should be"),
    (_OK + 'layout = "BODY_99"\n', "inputs.trials.0.layout", "unknown keypoint layout 'BODY_99'"),
    ('[[inputs.trials]]\nname = "t"\n', "inputs.trials.0", "either keypoints"),
    ('[[inputs.trials]]\nname = "t"\nkeypoints = "k.npz"\nfps = 60.0\n', "inputs.trials.0", "go with cameras"),
    ('[inputs]\nfolder = 3\n', "inputs.folder", "valid string"),
    # issue 16 defect 6: names that become file names
    ('[[inputs.trials]]\nname = ".."\nkeypoints = "k.npz"\n', "inputs.trials.0.name", "not a plain name"),
    ('[[inputs.trials]]\nname = "a/b"\nkeypoints = "k.npz"\n', "inputs.trials.0.name", "not a plain name"),
    ('[[inputs.trials]]\nname = "t"\ncameras = {"../../x" = "a"}\n', "inputs.trials.0.cameras", "'../../x'"),
    ('[[inputs.trials]]\nname = "t"\ncameras = {"/abs" = "a"}\n', "inputs.trials.0.cameras", "'/abs'"),
    ('[inputs]\nboards = {"../../ESCAPED/x" = ["b/"]}\n', "inputs.boards", "'../../ESCAPED/x'"),
    ('[inputs]\nannotations = [".json"]\n', "inputs.annotations", "not a plain name"),
    # issue 16 defect 2: one result file for two annotation files
    ('[inputs]\nannotations = ["a/clip.json", "b/clip.json"]\n', "inputs.annotations", "both write match/clip.json"),
])
def test_malformed_session_configs_exit_2_naming_file_and_key(tmp_path, capsys, text, key, problem):
    cfg = tmp_path / "s.toml"
    cfg.write_text(text)
    assert main(["run", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith(f"mitori: error: {cfg}: ") and key in err and problem in err, err
    assert not (tmp_path / "mitori-out").exists()


def test_run_command_lists_the_runners_stages():
    from mitori.commands.run import STAGES
    from mitori.runner import STAGES as RUNNER_STAGES

    assert STAGES == RUNNER_STAGES


def test_shipped_demo_session_config_validates_and_comments_every_key():
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "configs" / "pose2sim_demo_session.toml"
    conf = load_config(path)
    trial = conf.inputs.trials[0]
    assert sorted(trial.cameras) == ["cam01", "cam02", "cam03", "cam04"] and trial.sync
    assert conf.inputs.calibration.endswith(".qca.txt")
    keys = [line for line in path.read_text().splitlines() if "=" in line.split("#")[0]]
    assert keys and all("#" in line for line in keys), [line for line in keys if "#" not in line]

"""Fuzz-style: hundreds of generated malformed inputs through the CLI.

Every one must give a non-zero exit, exactly one line on stderr, no traceback (an exception escaping ``main``
fails the test), and leave the previously written output file unchanged. Mutations are invalid by
construction (a truncated JSON document, a required key removed, a wrong type, a value out of range), so
none of them may succeed. Seeded: a failure names its case, which reproduces on its own.
"""

from __future__ import annotations

import json
import random
import tomllib

import pytest
import tomli_w

from mitori.cli import main
from mitori.config import load_config
from mitori.demo import write_inputs

N_CONFIG, N_CALIB, N_NOTES, N_H5, N_NPZ = 60, 50, 50, 25, 20


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    """Valid inputs and a teaching set, built once."""
    root = tmp_path_factory.mktemp("good")
    write_inputs(load_config(), root, boards=False)
    assert main(["triangulate", "--calibration", str(root / "truth/calibration.toml"),
                 "--keypoints", str(root / "inputs/swing_tracks.npz"), "-o", str(root / "swing.npz")]) == 0
    assert main(["teach", "add", str(root / "teaching.h5"), str(root / "swing.npz"), "--name", "swing"]) == 0
    return root


def _check(capsys, argv, output):
    output.write_text("previous result\n")
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert code in (1, 2), f"exit {code} for {argv}"
    assert len(err) == 1 and err[0].startswith("mitori: error: "), err
    assert output.read_text() == "previous result\n"


def _config_case(rng: random.Random) -> str:
    kind = rng.randrange(6)
    if kind == 0:
        return f"[{rng.choice(['match', 'teach', 'triangulate', 'demo'])}]\nbogus_{rng.randrange(99)} = 1\n"
    if kind == 1:
        key = rng.choice(["match.parts", "triangulate.min_cameras", "teach.dedup_threshold_mm", "demo.noise_px"])
        table, name = key.split(".")
        value = rng.choice(['"x"', "[1, 2]", "true", "{a = 1}"])
        return f"[{table}]\n{name} = {value}\n"
    if kind == 2:
        key = rng.choice(["triangulate.min_cameras = 1", "teach.dedup_threshold_mm = -5.0", "demo.dropout = 1.5",
                          "match.sigma_img_px = 0.0", "match.parts = 5", "run.workers = 0"])
        table, rest = key.split(".", 1)
        return f"[{table}]\n{rest}\n"
    if kind == 3:
        return rng.choice(["[match\nparts = 8\n", "[match]\nparts = [8\n", "[match]\nresidual = \"line\n",
                           "x = \n", "[[inputs.trials]\n"]) + "#" * rng.randrange(3)
    if kind == 4:
        return bytes(rng.randrange(256) for _ in range(rng.randrange(1, 64))).decode("latin-1") + "\n= ="
    return f"[{rng.choice(['mtach', 'teech', 'triangle', 'inptus'])}]\nx = 1\n"


@pytest.mark.parametrize("case", range(N_CONFIG))
def test_malformed_configs(tmp_path, capsys, case):
    """The marker is the demo's own ``summary.json`` in its ``--out`` folder: a run that got anywhere would
    rewrite it (or write beside it)."""
    cfg = tmp_path / "bad.toml"
    cfg.write_text(_config_case(random.Random(case)), encoding="latin-1")
    out = tmp_path / "o"
    out.mkdir()
    _check(capsys, ["demo", "--out", out, "--config", cfg], out / "summary.json")
    assert [p.name for p in out.iterdir()] == ["summary.json"]


def test_the_config_marker_can_fail(tmp_path, capsys):
    """A valid config does rewrite the marker, so the check above is not vacuous (the demo is stopped at its first
    step, the scene's input files, by an unwritable path: that still proves it began writing into ``--out``)."""
    out = tmp_path / "o"
    out.mkdir()
    (out / "summary.json").write_text("previous result\n")
    (out / "inputs").write_text("a file where the demo wants a folder")
    assert main(["demo", "--out", str(out)]) == 1
    assert (out / "truth" / "calibration.toml").is_file()        # it started writing: the marker guards real output


def _replace_first_number(value, new):
    if isinstance(value, list):
        return [_replace_first_number(value[0], new)] + value[1:] if value else [new]
    return new


def _calibration_case(text: str, rng: random.Random) -> str:
    doc = tomllib.loads(text)
    cam = doc[rng.choice([k for k in doc if k != "metadata"])]
    key = rng.choice(["size", "matrix", "distortions", "rotation", "translation"])
    kind = rng.randrange(7)
    if kind == 0:
        del cam[key]
    elif kind == 1:
        cam[key] = rng.choice(["x", 3, [[1.0]], [1.0, 2.0, 3.0, 4.0, 5.0, 6.0], [], True])
    elif kind in (2, 3):  # one number of the value becomes a string, or NaN / infinity
        cam[key] = _replace_first_number(cam[key], rng.choice(["0.5", "one"]) if kind == 2
                                         else rng.choice([float("nan"), float("inf")]))
    elif kind == 4:
        cam["size"] = [-cam["size"][0], cam["size"][1]]
    elif kind == 5:
        dumped = tomli_w.dumps(doc)
        return dumped[: rng.randrange(10, len(dumped) // 2)] + "\n[[["
    else:
        return rng.choice(["", "fisheye = 1\n", "[cam_0]\nname = 3\n", "\x00\x01binary"])
    return tomli_w.dumps(doc)


@pytest.mark.parametrize("case", range(N_CALIB))
def test_malformed_calibrations(good, tmp_path, capsys, case):
    bad = tmp_path / "calib.toml"
    bad.write_text(_calibration_case((good / "truth/calibration.toml").read_text(), random.Random(1000 + case)))
    out = tmp_path / "out.npz"
    _check(capsys, ["triangulate", "--calibration", bad, "--keypoints", good / "inputs/swing_tracks.npz", "-o", out],
           out)


def _annotation_case(doc: dict, rng: random.Random) -> str:
    doc = json.loads(json.dumps(doc))
    frame = doc["frames"][0]
    joint = rng.choice(list(frame["points"]))
    kind = rng.randrange(8)
    if kind == 0:
        text = json.dumps(doc)
        return text[: rng.randrange(0, len(text) - 1)]
    if kind == 1:
        del doc[rng.choice(["image_size", "frames"])]         # fps and focal_px are optional
    elif kind == 2:
        frame["points"][joint + rng.choice(["x", "_", "s"])] = frame["points"].pop(joint)
    elif kind == 3:
        frame["points"][joint] = rng.choice([[1e6, 10.0], [-50.0, 10.0], [10.0, 1e5]])
    elif kind == 4:
        frame["points"][joint] = rng.choice([["a", 1], [1], [1, 2, 3, 4], None, {"x": 1}, [True, 1]])
    elif kind == 5:
        return json.dumps(doc).replace(json.dumps(frame["points"][joint][0]), "NaN", 1)
    elif kind == 6:
        key = rng.choice(["fps", "focal_px", "image_size", "frames"])
        doc[key] = rng.choice([-1, "x", [], [0, 0]] + ([] if key in ("fps", "focal_px") else [None]))
    else:
        frame["points"] = {j: v for j, v in list(frame["points"].items())[:rng.randrange(0, 4)]}
    return json.dumps(doc)


@pytest.mark.parametrize("case", range(N_NOTES))
def test_malformed_annotations(good, tmp_path, capsys, case):
    doc = json.loads((good / "inputs/broadcast_clicks.json").read_text())
    bad = tmp_path / "clicks.json"
    bad.write_text(_annotation_case(doc, random.Random(2000 + case)))
    out = tmp_path / "result.json"
    _check(capsys, ["match", good / "teaching.h5", bad, "-o", out], out)


@pytest.mark.parametrize("case", range(N_H5))
def test_truncated_teaching_sets(good, tmp_path, capsys, case):
    data = (good / "teaching.h5").read_bytes()
    bad = tmp_path / "t.h5"
    bad.write_bytes(data[: random.Random(3000 + case).randrange(0, len(data) - 1)])
    out = tmp_path / "result.json"
    argv = (["match", bad, good / "inputs/broadcast_clicks.json", "-o", out] if case % 2
            else ["teach", "info", bad])
    _check(capsys, argv, out)


@pytest.mark.parametrize("case", range(N_NPZ))
def test_truncated_tracks(good, tmp_path, capsys, case):
    data = (good / "inputs/swing_tracks.npz").read_bytes()
    bad = tmp_path / "tracks.npz"
    bad.write_bytes(data[: random.Random(4000 + case).randrange(0, len(data) - 1)])
    out = tmp_path / "out.npz"
    _check(capsys, ["triangulate", "--calibration", good / "truth/calibration.toml", "--keypoints", bad, "-o", out],
           out)

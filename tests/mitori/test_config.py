"""Run configs: defaults, typed overrides, unknown keys with hints, wrong types, round trip."""

from __future__ import annotations

import pytest

from base.errors import ConfigError
from mitori.config import RunConfig, config_to_toml, load_config, parse_override, save_resolved


def _write(tmp_path, text):
    path = tmp_path / "run.toml"
    path.write_text(text)
    return path


def test_defaults_and_file_values(tmp_path):
    assert load_config() == RunConfig()
    conf = load_config(_write(tmp_path, "[match]\nparts = 4\nresidual = 'line'\n[triangulate]\nmin_cameras = 3\n"))
    assert conf.match.parts == 4 and conf.match.residual == "line" and conf.triangulate.min_cameras == 3
    assert conf.teach == RunConfig().teach


@pytest.mark.parametrize("text, value", [
    ("triangulate.min_cameras=3", 3), ("match.residual=point", "point"), ('match.residual="point"', "point"),
    ("match.fit.mirror_start=false", False), ("teach.dedup_threshold_mm=2.5", 2.5), ("match.index.mode=off", "off"),
])
def test_overrides_are_typed_like_toml(text, value):
    parts, parsed = parse_override(text)
    assert parsed == value
    node = load_config(None, [text])
    for part in parts:
        node = getattr(node, part)
    assert node == value


@pytest.mark.parametrize("text, key, value", [
    ("match.robust=none", "fit.loss", "linear"), ("match.robust=cauchy", "fit.loss", "cauchy"),
    ("match.max_iter=7", "fit.max_iter", 7), ("match.index=off", "index.mode", "off"),
    ("match.index_candidates=5", "index.candidates", 5), ("match.viterbi_jump_px=1.5", "viterbi.jump_px", 1.5),
    ("triangulate.huber_px=4.0", "loss_scale_px", 4.0),
])
def test_keys_of_earlier_versions_are_still_read(text, key, value):
    """Flat ``[match]`` keys (and ``triangulate.huber_px``) of earlier configs land in today's keys."""
    node = getattr(load_config(None, [text]), text.split(".")[0])
    for part in key.split("."):
        node = getattr(node, part)
    assert node == value


def test_override_beats_file(tmp_path):
    path = _write(tmp_path, "[match]\nparts = 8\n")
    assert load_config(path, ["match.parts=4"]).match.parts == 4


@pytest.mark.parametrize("text, message", [
    ("[triangulate]\nmin_camera = 3\n", r"unknown key 'triangulate\.min_camera' \(did you mean "
                                         r"'triangulate\.min_cameras'\?\)"),
    ("[tirangulate]\nmin_cameras = 3\n", r"unknown key 'tirangulate' \(did you mean 'triangulate'\?\)"),
    ("[triangulate]\nmin_cameras = '3'\n", r"triangulate\.min_cameras: Input should be a valid integer.*got '3'"),
    ("[triangulate]\nmin_cameras = 1\n", r"triangulate\.min_cameras: Input should be greater than or equal to 2"),
    ("[match]\nparts = 5\n", r"match\.parts: Input should be 4, 8 or 'all'"),
    ("[match]\nresidual = 'points'\n", r"match\.residual: Input should be 'line', 'point' or 'normal_tangential'"),
    ("[match]\nsigma_img_px = nan\n", r"match\.fit\.sigma_img_px"),
    ("[match.fit]\nloss = 'none'\n", r"match\.fit\.loss: Input should be 'linear', 'huber', 'soft_l1' or 'cauchy'"),
    ("[match.fit]\nmin_scale_px_per_m = 10.0\nmax_scale_px_per_m = 5.0\n", r"match\.fit: .*min_scale_px_per_m"),
    ("match = 3\n", r"match: Input should be"),
    ("[match\nparts = 8\n", r"not a valid TOML file"),
])
def test_bad_configs_name_file_and_key(tmp_path, text, message):
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError, match=message) as info:
        load_config(path)
    assert str(path) in str(info.value) and info.value.exit_code == 2


@pytest.mark.parametrize("text", ["nonsense", "match.parts", "=3", "match..parts=3", "match.parts="])
def test_malformed_overrides(text):
    with pytest.raises(ConfigError, match="--set"):
        load_config(None, [text])


def test_override_into_a_value_is_an_error():
    with pytest.raises(ConfigError, match="is a value, not a table"):
        load_config(None, ["match.parts=8", "match.parts.x=1"])


def test_resolved_config_round_trips(tmp_path):
    conf = load_config(None, ["match.parts=8", "demo.seed=3", "teach.dedup_threshold_mm=0"])
    path = save_resolved(conf, tmp_path / "resolved.toml")
    assert load_config(path) == conf
    assert "dedup_threshold_mm = 0.0" in config_to_toml(conf)


def test_missing_config_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="config file not found"):
        load_config(tmp_path / "none.toml")


def test_example_config_is_the_commented_defaults():
    from pathlib import Path

    from mitori.config import commented_template

    path = Path(__file__).resolve().parents[2] / "configs" / "demo.toml"
    assert load_config(path) == RunConfig()
    # the example is generated from the schema, so its values and comments cannot drift from the code
    assert path.read_text() == commented_template() + "\n"


@pytest.mark.parametrize("name, kwargs", [("lab_session.toml", {"examples": True}),
                                          ("broadcast_match.toml", {"tables": ("match",)})])
def test_example_configs_are_generated_from_the_schema(name, kwargs):
    from pathlib import Path

    from mitori.config import commented_template

    path = Path(__file__).resolve().parents[2] / "configs" / name
    assert load_config(path) == RunConfig()
    assert path.read_text() == commented_template(**kwargs) + "\n"


def test_init_writes_the_lab_template(tmp_path, capsys):
    from mitori.cli import main
    from mitori.config import commented_template

    assert main(["init", str(tmp_path / "s")]) == 0
    assert (tmp_path / "s/session.toml").read_text() == commented_template(examples=True) + "\n"
    assert main(["init", str(tmp_path / "s")]) == 1
    assert "already exists" in capsys.readouterr().err
    assert main(["init", str(tmp_path / "s"), "--force"]) == 0

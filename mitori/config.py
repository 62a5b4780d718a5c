"""Run configs: one TOML file per run, one table per stage, typed ``--set table.key=value`` overrides.

The schema of each table is its stage's config class (the only place defaults live). Errors are
``ConfigError`` (exit code 2) naming the file and the key, with a "did you mean" hint for unknown keys.
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path
from typing import Any

import tomli_w
from pydantic import BaseModel, Field

from base.config import StageConfig, validate_table
from base.errors import ConfigError
from base.files import read_document, write_text_atomic
from capture.calibration.config import CalibrateConfig
from capture.detect.config import DetectConfig
from match.config import MatchConfig
from mitori.demo.config import DemoConfig
from mitori.session_config import InputsConfig, RunTable
from teaching.config import TeachConfig
from triangulate.config import RefineConfig, SyncConfig, TriangulateConfig


class RunConfig(StageConfig):
    """A whole run: one table per stage."""

    run: RunTable = Field(default_factory=RunTable, description="how the run executes")
    inputs: InputsConfig = Field(default_factory=InputsConfig, description="the session's input files")
    calibrate: CalibrateConfig = Field(default_factory=CalibrateConfig, description="board images -> calibrated "
                                                                                    "cameras")
    detect: DetectConfig = Field(default_factory=DetectConfig, description="footage -> 2D joints, for trial "
                                                                           "cameras given as videos or image "
                                                                           "folders")
    sync: SyncConfig = Field(default_factory=SyncConfig, description="camera time offsets from the motion, for "
                                                                     "trials with sync = true")
    refine: RefineConfig = Field(default_factory=RefineConfig, description="the rig's camera poses refined from "
                                                                           "the subject's 2D joints, before "
                                                                           "triangulating (off unless enabled)")
    demo: DemoConfig = Field(default_factory=DemoConfig, description="the synthetic demo scene (mitori demo)")
    triangulate: TriangulateConfig = Field(default_factory=TriangulateConfig, description="2D tracks -> 3D")
    teach: TeachConfig = Field(default_factory=TeachConfig, description="3D motions -> teaching set")
    match: MatchConfig = Field(default_factory=MatchConfig, description="broadcast clicks -> pose")


def parse_override(text: str) -> tuple[list[str], Any]:
    """``"a.b=value"`` -> (["a", "b"], value), the value read as a TOML literal (bare words as strings)."""
    key, sep, raw = text.partition("=")
    parts = key.strip().split(".")
    if not sep or not all(parts) or not raw.strip():
        raise ConfigError(f"--set {text!r}: expected TABLE.KEY=VALUE, e.g. triangulate.min_cameras=3")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()  # a bare word such as `point`: a string, as a user would mean it
    return parts, value


def apply_overrides(doc: dict, overrides: list[str]) -> dict:
    """A copy of ``doc`` with each ``table.key=value`` override set."""
    doc = _deep_copy(doc)
    for text in overrides:
        parts, value = parse_override(text)
        node = doc
        for part in parts[:-1]:
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise ConfigError(f"--set {text!r}: {part!r} is a value, not a table")
            node = child
        node[parts[-1]] = value
    return doc


def _deep_copy(doc: dict) -> dict:
    return {k: _deep_copy(v) if isinstance(v, dict) else v for k, v in doc.items()}


def validate_config(doc: dict, source: str | os.PathLike | None = None) -> RunConfig:
    """Validate a config document; ``ConfigError`` naming ``source`` and the first bad key otherwise."""
    return validate_table(RunConfig, doc, source)


def load_config(path: str | os.PathLike | None = None, overrides: list[str] | None = None) -> RunConfig:
    """Read a run config TOML (or the defaults when ``path`` is None) and apply ``--set`` overrides.

    Raises:
        FileNotFoundError: no such file.
        ConfigError: unparsable TOML, unknown key, wrong type or out-of-range value.
    """
    doc: dict = {}
    if path is not None:
        doc = read_document(path, "config file", "toml", ConfigError)
    source = path if not overrides else f"{path or 'defaults'} with --set"
    return validate_config(apply_overrides(doc, overrides or []), source)


def config_to_toml(config: BaseModel) -> str:
    """The resolved config as TOML text (every key, defaults included)."""
    return tomli_w.dumps(config.model_dump(mode="json", exclude_none=True))


def save_resolved(config: BaseModel, path: str | os.PathLike) -> Path:
    """Write the resolved config beside a run's outputs, atomically; reading it back reproduces the run."""
    write_text_atomic(path, config_to_toml(config))
    return Path(path)


def _toml_value(value) -> str:
    """``value`` as a one-line TOML literal (tables inline)."""
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + "}"
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return tomli_w.dumps({"v": value}).strip()[len("v = "):]


_HEADER = ["# mitori run config: one table per stage. Every key is optional; shown here with its default.",
           "# Override any key on the command line: --set table.key=value", ""]

#: What ``mitori init`` shows in place of the empty ``[inputs]`` lists: a session's files, commented out.
_INPUT_EXAMPLES = {
    "boards": ['# boards = {cam_0 = ["boards/cam_0/"], cam_1 = ["boards/cam_1/"]}  # or: calibration = "calib.toml"'],
    "trials": ["# [[inputs.trials]] tables (after this table), one per trial, with a source per camera (a video,",
               "# an image folder, an OpenPose folder, a COCO/HALPE .json, a DeepLabCut .csv/.h5, a plain .csv/.npz):",
               '#   [[inputs.trials]]', '#   name = "swing_01"',
               "#   fps = 60.0                # unset: each file's own",
               '#   layout = "BODY_25B"       # of OpenPose/COCO files; unset: told apart by the data',
               '#   sync = false              # find time offsets between the cameras first ([sync])',
               '#   cameras = {cam01 = "videos/cam01.mp4", cam02 = "pose/cam02_json/"}',
               "# or one tracks file of every camera:", '#   keypoints = "tracks/swing_01.npz"',
               "# (see docs/sessions.md)"],
    "annotations": ['# annotations = ["broadcast/clip_01.json"]'],
}


def commented_template(config: RunConfig | None = None, tables: tuple[str, ...] | None = None,
                       examples: bool = False) -> str:
    """A run config with every key of ``tables`` (default: all), each with its description as a comment.

    Args:
        config: the values to show (default: the defaults).
        tables: which tables, in schema order.
        examples: show commented examples instead of the empty ``[inputs]`` lists (``mitori init``).
    """
    config = config or RunConfig()
    lines = list(_HEADER)
    for table, field in RunConfig.model_fields.items():
        if tables is None or table in tables:
            section = getattr(config, table)
            commented = set(getattr(type(section), "TEMPLATE_COMMENTED", ()))  # e.g. keys a preset decides
            lines += _table_lines(table, field.description, section, commented, examples)
    return "\n".join(lines)


def _table_lines(name: str, description: str, section: BaseModel, commented: set[str], examples: bool) -> list[str]:
    """``[name]`` with each key and its description; nested tables follow as ``[name.key]``."""
    lines, nested = [f"[{name}]  # {description}"], []
    for key, sub in type(section).model_fields.items():
        value = getattr(section, key)
        if isinstance(value, BaseModel):
            nested.append((key, sub.description, value))
            continue
        if examples and name == "inputs" and key in _INPUT_EXAMPLES and not value:
            lines.append(f"# {key}: {sub.description}")
            lines.extend(_INPUT_EXAMPLES[key])
            continue
        text = f"{key} = {_toml_value(value)}" if value is not None else f"# {key} = (unset)"
        if key in commented:
            text = "# " + text
        lines.append(f"{text:<32} # {sub.description}")
    lines.append("")
    for key, text, value in nested:
        inner = {k.split(".", 1)[1] for k in commented if k.startswith(key + ".")}
        lines += _table_lines(f"{name}.{key}", text, value, inner, examples)
    return lines

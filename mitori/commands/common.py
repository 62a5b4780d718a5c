"""Arguments several commands share."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_config_args(parser: argparse.ArgumentParser, table: str | None, example: str) -> None:
    """``--config FILE`` and repeatable ``--set TABLE.KEY=VALUE`` for a command that uses ``[table]`` (or all)."""
    used = f"its [{table}] table is used" if table else "every table is used"
    parser.add_argument("--config", type=Path, help=f"run config TOML; {used} (default: the built-in defaults)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="TABLE.KEY=VALUE",
                        help=f"override a config value, e.g. --set {example} (repeatable)")


def add_input_args(p: argparse.ArgumentParser, keypoints_help: str) -> None:
    """``--calibration``, ``--keypoints`` (repeatable, several per flag) and ``--layout``."""
    p.add_argument("--calibration", type=Path, required=True,
                   help="Anipose/Pose2Sim calibration TOML, or a Qualisys .qca / .qca.txt")
    p.add_argument("--keypoints", nargs="+", action="extend", required=True, metavar="[NAME=]PATH",
                   help=keypoints_help)
    p.add_argument("--layout", default=None, help="keypoint layout of OpenPose/COCO files: BODY_25, BODY_25B, "
                                                  "COCO_18, COCO_17, HALPE_26 (default: by keypoint count)")


def checked_inputs(args: argparse.Namespace):
    """The calibration checked to exist, the keypoint sources and the layout's name; ConfigError otherwise."""
    from base.errors import ConfigError
    from capture.keypoints import get_layout

    if not args.calibration.is_file():
        raise ConfigError("calibration file not found", args.calibration)
    try:
        layout = get_layout(args.layout).name if args.layout else None
    except ValueError as exc:
        raise ConfigError(f"--layout: {exc}") from None
    return keypoint_sources(args.keypoints), layout


def source_paths(sources) -> list[Path]:
    """The paths of :func:`keypoint_sources`' result (one path, a list, or ``{name: path}``)."""
    if isinstance(sources, dict):
        return list(sources.values())
    return list(sources) if isinstance(sources, list) else [sources]


def keypoint_sources(values: list[str]):
    """``[NAME=]PATH`` arguments -> one path, a list of paths, or ``{name: path}``; ConfigError if mixed."""
    from base.errors import ConfigError

    named = [v.partition("=") for v in values]
    if all(sep for _, sep, _ in named):
        names = [n for n, _, _ in named]
        if len(set(names)) != len(names):
            raise ConfigError(f"--keypoints: camera names repeat: {names}")
        return {n: Path(p) for n, _, p in named}
    if any(sep for _, sep, _ in named):
        raise ConfigError("--keypoints: name every source (NAME=PATH) or none of them")
    return Path(values[0]) if len(values) == 1 else [Path(v) for v in values]

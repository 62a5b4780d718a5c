"""``mitori calibrate intrinsics|rig``: board images or videos -> calibration TOML and report."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from base.errors import ConfigError
from mitori.commands.common import add_config_args

_NUMBER = r"(\d+(?:\.\d*)?(?:[eE][-+]?\d+)?)"
_BOARD = re.compile(rf"^(charuco|checkerboard):(\d+)x(\d+):{_NUMBER}(?::{_NUMBER})?(?::(\w+))?$")
_BOARD_HELP = ("board as KIND:SXxSY:SQUARE_M[:MARKER_M[:DICT]] in squares and metres, e.g. charuco:10x7:0.1:0.075 "
               "or checkerboard:10x7:0.025 (default: the [calibrate] table)")


def add_parser(sub) -> None:
    p = sub.add_parser("calibrate", help="calibrate cameras from images or videos of a board",
                       description="Calibrate one camera's intrinsics, or a whole rig (intrinsics, extrinsics "
                                   "with bundle adjustment), from images or videos of a checkerboard or ChArUco "
                                   "board. Writes an Anipose/Pose2Sim calibration TOML and, with --report, "
                                   "report.json and PNG pictures. Views not used are listed with the reason; a "
                                   "fit that fails its checks (RMS, focal length, distortion) writes no "
                                   "calibration and exits 1. A rig needs a ChArUco board or a checkerboard with "
                                   "odd x even inner corners (e.g. checkerboard:5x8:0.06 for 4x7). See "
                                   "docs/calibration.md.")
    kinds = p.add_subparsers(dest="kind", metavar="KIND")
    kinds.required = True
    one = kinds.add_parser("intrinsics", help="one camera's intrinsics from board images or a video")
    one.add_argument("images", nargs="+", help="image files, directories of images, glob patterns or a video")
    one.add_argument("--name", default="cam_0", help="camera name in the output (default: cam_0)")
    rig = kinds.add_parser("rig", help="a rig from synchronised board views of every camera")
    rig.add_argument("--camera", dest="cameras", action="append", required=True, metavar="NAME=PATH[,PATH...]",
                     help="a camera and its views in order (images, a directory, a glob or a video); repeat "
                          "for every camera, in the order of the output")
    rig.add_argument("--intrinsics", type=Path, default=None,
                     help="calibration TOML with known intrinsics (default: calibrate them from the same views)")
    for q in (one, rig):
        q.add_argument("-o", "--output", type=Path, required=True, help="calibration TOML to write")
        q.add_argument("--report", type=Path, default=None, help="directory for report.json and PNGs")
        q.add_argument("--board", default=None, help=_BOARD_HELP)
        add_config_args(q, "calibrate", "calibrate.square_m=0.05")
        q.set_defaults(run=run)
    from mitori.commands.calibrate_subject import add_subject_parsers  # refine, people: a rig from the subject

    add_subject_parsers(kinds)


def board_overrides(spec: str | None) -> list[str]:
    """``--board`` as ``--set calibrate.*`` overrides; ConfigError (exit 2) on a malformed spec."""
    if spec is None:
        return []
    match = _BOARD.match(spec)
    if not match:
        raise ConfigError(f"--board {spec!r}: expected KIND:SXxSY:SQUARE_M[:MARKER_M[:DICT]], "
                          "e.g. charuco:10x7:0.1:0.075")
    kind, sx, sy, square, marker, dictionary = match.groups()
    out = [f"calibrate.board={kind}", f"calibrate.squares_x={sx}", f"calibrate.squares_y={sy}",
           f"calibrate.square_m={float(square)!r}"]
    if marker:
        out.append(f"calibrate.marker_m={float(marker)!r}")
    if dictionary:
        out.append(f'calibrate.dictionary="{dictionary}"')
    return out


def parse_cameras(items: list[str]) -> dict[str, list[str]]:
    """``["cam_0=a.mp4", "cam_1=dir/,more.png"]`` -> ``{"cam_0": ["a.mp4"], ...}``; ConfigError on bad items."""
    cameras: dict[str, list[str]] = {}
    for item in items:
        name, sep, paths = item.partition("=")
        if not sep or not name or not paths:
            raise ConfigError(f"--camera {item!r}: expected NAME=PATH[,PATH...]")
        if name in cameras:
            raise ConfigError(f"--camera {name!r} given twice")
        cameras[name] = [p for p in paths.split(",") if p]
    return cameras


def run(args: argparse.Namespace) -> int:
    from base.outputs import check_outputs
    from capture.calibration import run as calibrate_run
    from mitori.config import load_config

    sources = args.images if args.kind == "intrinsics" else [
        p for paths in parse_cameras(args.cameras).values() for p in paths] + [args.intrinsics]
    check_outputs([args.config, *sources], [args.output], folders=[args.report])
    config = load_config(args.config, board_overrides(args.board) + args.overrides)
    if args.kind == "intrinsics":
        path = calibrate_run.main_intrinsics(config.calibrate, args.images, args.output, args.name, args.report)
    else:
        path = calibrate_run.main_rig(config.calibrate, parse_cameras(args.cameras), args.output, args.report,
                                      args.intrinsics)
    print(f"wrote {path}" + (f" and {args.report}/" if args.report else ""))
    return 0

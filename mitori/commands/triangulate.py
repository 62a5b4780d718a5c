"""``mitori triangulate``: calibration + 2D keypoints -> 3D motion."""

from __future__ import annotations

import argparse
from pathlib import Path

from mitori.commands.common import add_config_args


def add_parser(sub) -> None:
    p = sub.add_parser(
        "triangulate", help="triangulate 2D joint tracks into a 3D motion",
        description="Triangulate 2D keypoints with the cameras of a calibration TOML. --keypoints takes one "
                    "source per camera (the i-th belongs to the i-th camera of the calibration unless written "
                    "NAME=PATH): an OpenPose JSON folder, a COCO-style .json, a DeepLabCut .csv/.h5, a plain "
                    ".csv/.npz; or one tracks .npz holding every camera (xy (C, F, J, 2), score, joint_names, "
                    "camera_names, fps). Writes the motion and a quality report (OUT with suffix .json).")
    p.add_argument("--calibration", type=Path, required=True,
                   help="Anipose/Pose2Sim calibration TOML, or a Qualisys .qca / .qca.txt")
    p.add_argument("--keypoints", nargs="+", action="extend", required=True, metavar="[NAME=]PATH",
                   help="keypoint sources, one per camera (or one tracks .npz with every camera)")
    p.add_argument("--layout", default=None, help="keypoint layout of OpenPose/COCO files: BODY_25, BODY_25B, "
                                                  "COCO_18, COCO_17, HALPE_26 (default: by keypoint count)")
    p.add_argument("--fps", type=float, default=30.0, help="frame rate of detector outputs (default: 30)")
    p.add_argument("--offsets", type=Path, default=None,
                   help="offsets.json from mitori sync: every camera is resampled onto the reference camera's "
                        "timeline (its frame rates are the ones recorded there) before triangulating")
    p.add_argument("--robust", action=argparse.BooleanOptionalAction, default=None,
                   help="drop inconsistent cameras per point (default: triangulate.robust)")
    p.add_argument("--smooth", action=argparse.BooleanOptionalAction, default=None,
                   help="refine the whole clip with a smoothness term (default: triangulate.smooth)")
    p.add_argument("-o", "--output", type=Path, required=True,
                   help="output motion: .npz (with quality arrays), .trc, .csv, .c3d or .h5")
    p.add_argument("--name", default=None, help="motion name (default: the output file's stem)")
    add_config_args(p, "triangulate", "triangulate.max_reproj_error_px=8")
    p.set_defaults(run=run)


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


def run(args: argparse.Namespace) -> int:
    from base.errors import ConfigError
    from mitori.config import load_config
    from triangulate.run import main

    config = load_config(args.config, args.overrides)
    update = {k: v for k, v in (("robust", args.robust), ("smooth", args.smooth)) if v is not None}
    conf = config.triangulate.model_copy(update=update)
    if not args.calibration.is_file():
        raise ConfigError("calibration file not found", args.calibration)
    if not args.fps > 0:
        raise ConfigError(f"--fps: expected a positive frame rate, got {args.fps}")
    try:
        from capture.keypoints import get_layout

        layout = get_layout(args.layout).name if args.layout else None
    except ValueError as exc:
        raise ConfigError(f"--layout: {exc}") from None
    main(conf, args.calibration, keypoint_sources(args.keypoints), args.output, args.name or args.output.stem,
         layout=layout, fps=args.fps, offsets=args.offsets)
    return 0

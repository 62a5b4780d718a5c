"""``mitori triangulate``: calibration + 2D keypoints -> 3D motion."""

from __future__ import annotations

import argparse
from pathlib import Path

from mitori.commands.common import add_config_args, add_input_args, checked_inputs


def add_parser(sub) -> None:
    p = sub.add_parser(
        "triangulate", help="triangulate 2D joint tracks into a 3D motion",
        description="Triangulate 2D keypoints with the cameras of a calibration TOML. --keypoints takes one "
                    "source per camera (the i-th belongs to the i-th camera of the calibration unless written "
                    "NAME=PATH): an OpenPose JSON folder, a COCO-style .json, a DeepLabCut .csv/.h5, a plain "
                    ".csv/.npz; or one tracks .npz holding every camera (xy (C, F, J, 2), score, joint_names, "
                    "camera_names, fps). Writes the motion and a quality report (OUT with suffix .json).")
    add_input_args(p, "keypoint sources, one per camera (or one tracks .npz with every camera)")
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


def run(args: argparse.Namespace) -> int:
    from base.errors import ConfigError
    from base.outputs import check_outputs
    from mitori.commands.common import source_paths
    from mitori.config import load_config
    from triangulate.run import main

    config = load_config(args.config, args.overrides)
    update = {k: v for k, v in (("robust", args.robust), ("smooth", args.smooth)) if v is not None}
    conf = config.triangulate.model_copy(update=update)
    sources, layout = checked_inputs(args)
    check_outputs([args.calibration, args.offsets, args.config, *source_paths(sources)],
                  [args.output, args.output.with_suffix(".json")])     # the motion and its quality report
    if not args.fps > 0:
        raise ConfigError(f"--fps: expected a positive frame rate, got {args.fps}")
    main(conf, args.calibration, sources, args.output, args.name or args.output.stem, layout=layout, fps=args.fps,
         offsets=args.offsets)
    return 0

"""``mitori triangulate``: calibration + 2D tracks -> 3D motion."""

from __future__ import annotations

import argparse
from pathlib import Path

from mitori.commands.common import add_config_args


def add_parser(sub) -> None:
    p = sub.add_parser("triangulate", help="triangulate 2D joint tracks into a 3D motion",
                       description="Triangulate a tracks file (.npz: xy (C, F, J, 2), score, joint_names, "
                                   "camera_names, fps) with the cameras of a calibration TOML.")
    p.add_argument("--calibration", type=Path, required=True, help="Anipose/Pose2Sim calibration TOML")
    p.add_argument("--keypoints", type=Path, required=True, help="2D tracks (.npz)")
    p.add_argument("-o", "--output", type=Path, required=True, help="output motion (.npz)")
    p.add_argument("--name", default=None, help="motion name (default: the output file's stem)")
    add_config_args(p, "triangulate", "triangulate.min_cameras=3")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from mitori.config import load_config
    from triangulate.run import main

    config = load_config(args.config, args.overrides)
    main(config.triangulate, args.calibration, args.keypoints, args.output, args.name or args.output.stem)
    return 0

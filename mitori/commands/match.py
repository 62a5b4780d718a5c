"""``mitori match``: teaching set + broadcast clicks -> poses."""

from __future__ import annotations

import argparse
from pathlib import Path

from mitori.commands.common import add_config_args


def add_parser(sub) -> None:
    p = sub.add_parser("match", help="match clicked broadcast frames against a teaching set",
                       description="Fit the teaching poses to the clicks of each annotated frame and write the "
                                   "best pose, its fitted camera and the score curves as JSON.",
                       epilog="Formats: the annotation file (every field, unit and pixel convention) is described "
                              "in docs/annotations.md; the results file (camera R world-to-camera, joints2d = "
                              "scale * (R X)[:2] + t, the perspective variant, score-curve rows -> (motion, "
                              "teaching frame)) in docs/match_results.md. Frames sharing a clip id are matched "
                              "jointly; the index cache lives in $XDG_CACHE_HOME/mitori/index (nothing is "
                              "written beside the teaching set); defaults and their measurements: docs/matching.md.")
    p.add_argument("teaching", type=Path, help="teaching set (.h5)")
    p.add_argument("annotations", type=Path, help="annotation file (.json) with the clicked joints "
                                                  "(docs/annotations.md)")
    p.add_argument("-o", "--output", type=Path, required=True, help="results (.json, docs/match_results.md)")
    p.add_argument("--figures", type=Path, metavar="DIR",
                   help="also write PNG pictures (score curve, clicks with fitted axes, 3D pose) into DIR")
    p.add_argument("--preset", choices=("default", "paper"),
                   help="method preset: default (ours) or paper (the paper's method exactly); --set keys still win")
    add_config_args(p, "match", "match.parts=8")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from base.outputs import check_outputs
    from match.run import main
    from mitori.config import load_config

    check_outputs([args.teaching, args.annotations, args.config], [args.output], folders=[args.figures])
    overrides = ([f"match.preset={args.preset}"] if args.preset else []) + list(args.overrides)
    config = load_config(args.config, overrides)
    path = main(config.match, args.teaching, args.annotations, args.output, args.figures)
    import json

    for entry in json.loads(path.read_text())["frames"]:
        status = (f"motion {entry['motion']} frame {entry['teaching_frame']} (score {entry['score']:.2f} px)"
                  if entry["ok"] else f"no fit: {entry['reason']}")
        clip = f"clip {entry['clip']} " if entry["clip"] else ""
        print(f"{clip}frame {entry['query_frame']}: {status}")
    return 0

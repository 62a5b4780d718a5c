"""``mitori match``: teaching set + broadcast clicks -> poses."""

from __future__ import annotations

import argparse
from pathlib import Path

from mitori.commands.common import add_config_args


def add_parser(sub) -> None:
    p = sub.add_parser("match", help="match clicked broadcast frames against a teaching set",
                       description="Fit every teaching pose to the clicks of each annotated frame and write the "
                                   "best pose, its fitted camera and the score curves as JSON.")
    p.add_argument("teaching", type=Path, help="teaching set (.h5)")
    p.add_argument("annotations", type=Path, help="annotation file (.json) with the clicked joints")
    p.add_argument("-o", "--output", type=Path, required=True, help="results (.json)")
    add_config_args(p, "match", "match.parts=8")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    import json

    from match.run import main
    from mitori.config import load_config

    config = load_config(args.config, args.overrides)
    path = main(config.match, args.teaching, args.annotations, args.output)
    for entry in json.loads(path.read_text())["results"]:
        status = (f"motion {entry['motion']} frame {entry['frame']} (score {entry['score']:.2f} px)"
                  if entry["ok"] else f"no fit: {entry['reason']}")
        print(f"frame {entry['query_frame']}: {status}")
    return 0

"""``mitori demo``: run the whole pipeline on the built-in synthetic capture."""

from __future__ import annotations

import argparse
from pathlib import Path

from mitori.commands.common import add_config_args


def add_parser(sub) -> None:
    p = sub.add_parser("demo", help="run the whole pipeline on the built-in synthetic capture",
                       description="Generate a synthetic multi-camera capture of a batting swing, triangulate it, "
                                   "build a teaching set, match broadcast clicks of another batter, and score "
                                   "every stage against the ground truth (OUT/summary.json).")
    p.add_argument("--out", type=Path, default=Path("mitori-demo"), help="output directory (default: ./mitori-demo)")
    add_config_args(p, None, "match.parts=8")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from base.outputs import check_outputs
    from mitori.config import load_config
    from mitori.demo import run_demo, summary_table

    check_outputs([args.config], [], folders=[args.out])
    config = load_config(args.config, args.overrides)
    summary = run_demo(args.out, config)
    print(summary_table(summary))
    print(f"outputs in {args.out}/ (summary.json, teaching.h5, match/, motions/, config.resolved.toml)")
    return 0

"""``mitori run CONFIG.toml``: run a session's stages, redoing only what changed."""

from __future__ import annotations

import argparse
from pathlib import Path

#: mitori.runner.STAGES, spelled out so that --help loads no runner (a test checks they agree).
STAGES = ("detect", "calibrate", "tracks", "sync", "refine", "triangulate", "teach", "match")


def add_parser(sub) -> None:
    p = sub.add_parser("run", help="run a session from its config file, redoing only what changed",
                       description="Run a session as CONFIG says: detect (joints in each trial camera's video or "
                                   "image folder; board corners) -> calibrate -> tracks (each trial's cameras "
                                   "read into one file) -> sync -> refine (the rig's poses from the subject, with "
                                   "[refine] enabled) -> triangulate -> teach -> match. A step is "
                                   "skipped when its stamp (config, input and output content hashes, version) "
                                   "matches; a change reruns it and everything downstream. Stamps name paths "
                                   "relative to the session folder, so a copied session reruns nothing.")
    p.add_argument("config_file", type=Path, metavar="CONFIG", help="run config TOML")
    p.add_argument("--from", dest="from_stage", choices=STAGES, help="rerun this stage and every later one")
    p.add_argument("--force", action="store_true", help="rerun every step")
    p.add_argument("--dry-run", action="store_true", help="say what would run and why; change nothing")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="TABLE.KEY=VALUE",
                   help="override a config value, e.g. --set triangulate.min_cameras=3 (repeatable)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from mitori.config import load_config
    from mitori.pipeline import describe, run_session

    config = load_config(args.config_file, args.overrides)
    check_steps(config, args.config_file)
    decisions = run_session(config, args.config_file.resolve().parent, force=args.force,
                            from_stage=args.from_stage, dry_run=args.dry_run, source=args.config_file)
    if not args.dry_run:
        print_refinement(decisions)
    print(describe(decisions))
    if not args.dry_run:
        print(f"{sum(d.run for d in decisions)} of {len(decisions)} steps ran")
    return 0


def print_refinement(decisions) -> None:
    """The refine step's table (each camera's change in degrees and mm, the error before and after), when it ran."""
    for d in decisions:
        if d.step.stage == "refine" and d.run:
            from triangulate.selfcal_run import describe_report

            print(f"{d.step.name}: the rig refined from the subject ({d.step.outputs[0]})")
            print(describe_report(d.step.outputs[1]))


def check_steps(config, config_file: Path) -> None:
    """Refuse a session whose step writes over a file that it, or a step of its stage or an earlier one, reads
    (``out_dir = "."`` beside the inputs; the stamp would then call the damage up to date), or over the config
    (``config.resolved.toml`` aside: it is read before it is rewritten, and running it reproduces it).

    Raises:
        ConfigError: naming the output, the input and the step.
    """
    from base.errors import ConfigError
    from base.outputs import check_outputs
    from mitori.pipeline import build_steps, with_absolute_paths
    from mitori.runner import STAGES

    base = config_file.resolve().parent
    config = with_absolute_paths(config, base)
    out = Path(config.run.out_dir)
    steps = build_steps(config, Path(config.inputs.folder), out, config_file)  # as run_session builds them
    for step in steps:
        reads = [p for s in steps if STAGES.index(s.stage) <= STAGES.index(step.stage) for p in s.inputs]
        try:
            check_outputs([config_file, *reads], step.outputs)
        except ConfigError as exc:
            raise ConfigError(f"step {step.name}: {exc.detail}", exc.path) from None

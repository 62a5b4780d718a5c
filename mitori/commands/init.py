"""``mitori init DIR``: write a commented starter config for a lab session."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser("init", help="write a commented starter config for a session",
                       description="Write DIR/session.toml: every table and key with its default and a one-line "
                                   "comment with its unit, and commented examples of the session's input files.")
    p.add_argument("folder", type=Path, metavar="DIR", help="the session folder (created if missing)")
    p.add_argument("--force", action="store_true", help="replace an existing session.toml")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from base.files import write_text_atomic
    from base.outputs import check_outputs
    from mitori.config import commented_template

    path = args.folder / "session.toml"
    check_outputs([], [path], folders=[args.folder])
    if path.exists() and not args.force:
        raise FileExistsError(f"{path}: already exists (use --force to replace it)")
    write_text_atomic(path, commented_template(examples=True) + "\n")
    print(f"wrote {path}: set [inputs], then `mitori run {path}`")
    return 0

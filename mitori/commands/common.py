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

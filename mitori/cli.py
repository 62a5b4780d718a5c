"""The ``mitori`` command line: ``mitori [-v] COMMAND ...``.

Each command is a module of :mod:`mitori.commands` with ``add_parser(subparsers)`` and ``run(args) -> int``,
so later commands slot in by adding a module to ``COMMANDS``. Errors become one line on stderr and an exit
code: 2 for usage and config errors, 1 for input and processing errors. A traceback is a bug.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading

from base.errors import MitoriError
from mitori import __version__
from mitori.commands import COMMANDS


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mitori",
        description="Learn 3D motion from a multi-camera capture; match broadcast frames against it.")
    parser.add_argument("--version", action="version", version=f"mitori {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0,
                        help="log progress (-v) or debugging detail (-vv) to stderr")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for command in COMMANDS:
        command.add_parser(sub)
    return parser


def _configure_logging(verbosity: int) -> None:
    level = logging.WARNING if verbosity == 0 else logging.INFO if verbosity == 1 else logging.DEBUG
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)


def _fail(exc: Exception, code: int) -> int:
    logging.getLogger("mitori").debug("details of the error below", exc_info=exc)
    text = f"{exc.filename}: {exc.strerror}" if isinstance(exc, OSError) and exc.filename else str(exc)
    print(f"mitori: error: {text}", file=sys.stderr)
    return code


def _interruptible() -> None:
    """Make Ctrl+C (SIGINT) raise KeyboardInterrupt even when the process inherited it ignored: a shell starts
    background jobs with SIGINT ignored, and Python then leaves it so, which made `mitori annotate` unstoppable."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.default_int_handler)


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit code."""
    _interruptible()
    parser = build_parser()
    args = parser.parse_args(argv)
    _configure_logging(args.verbose)
    try:
        return int(args.run(args) or 0)
    except MitoriError as exc:
        return _fail(exc, exc.exit_code)
    except (OSError, ValueError) as exc:  # bad input (stages raise ValueError) or the file system: exit 1
        return _fail(exc, 1)
    except KeyboardInterrupt:
        print("mitori: interrupted", file=sys.stderr)
        return 130

"""Running the CLI in-process, through ``mitori.cli.main(argv)``, with its exit code and output captured like a
subprocess's (``returncode``, ``stdout``, ``stderr``) but without starting an interpreter."""

from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass


@dataclass(frozen=True)
class Completed:
    """What a ``mitori`` invocation did: its exit code and the text it printed."""

    returncode: int
    stdout: str
    stderr: str


def mitori(*args) -> Completed:
    """``mitori ARGS...`` in this process (argparse's exits, such as ``--help`` and usage errors, included)."""
    from mitori.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main([str(a) for a in args])
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
    return Completed(code, out.getvalue(), err.getvalue())


def one_clean_error_line(proc: Completed, code: int, *needles: str) -> None:
    """``proc`` exited with ``code`` after one line on stderr (no traceback) holding every needle."""
    assert proc.returncode == code, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]

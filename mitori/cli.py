"""The ``mitori`` command line: ``mitori [-v] COMMAND ...``.

Each command is a module of :mod:`mitori.commands` with ``add_parser(subparsers)`` and ``run(args) -> int``,
so later commands slot in by adding a module to ``COMMANDS``. Errors become one line on stderr and an exit
code: 2 for usage and config errors, 1 for input and processing errors (a full disk, a file-size limit,
memory, nesting too deep, numbers too large); 130 after Ctrl+C and 143 after SIGTERM, both of which unwind
through the clean-up of temporary files. An unanticipated exception is an "internal error" line with a hint to
rerun with -v, which logs its traceback. A traceback on stderr is a bug.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import gc
import io
import logging
import signal
import sys
import threading

from base import interrupts
from base.errors import EXIT_INPUT, MitoriError, one_line, os_failure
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


@functools.cache
def _parser() -> argparse.ArgumentParser:
    """The parser, built once per process (15 ms each time: in-process callers such as the fault suite run the
    CLI hundreds of times; parse_args leaves no state behind, list defaults are copied)."""
    return build_parser()


def _configure_logging(verbosity: int) -> None:
    level = logging.WARNING if verbosity == 0 else logging.INFO if verbosity == 1 else logging.DEBUG
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)


def _fail(exc: BaseException, code: int, text: str | None = None) -> int:
    logging.getLogger("mitori").debug("details of the error below", exc_info=exc)
    text = text or (f"{exc.filename}: {exc.strerror}" if isinstance(exc, OSError) and exc.filename else str(exc))
    print(f"mitori: error: {one_line(text)}", file=sys.stderr)
    _release(exc)
    return code


def _release(exc: BaseException) -> None:
    """Free what the failed command's frames still hold, now, with stderr going to the -vv log: after a write
    failed on a full disk, HDF5 retries closing the file when h5py's objects die, fails again and h5py prints
    that traceback from a destructor, where nothing can catch it. The failure was already said in one line."""
    chain, seen = [], set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        chain.append(exc)
        exc = exc.__cause__ or exc.__context__
    if not any(isinstance(e, (OSError, RuntimeError)) for e in chain):
        return                                # nothing of a failed file write to free (and gc costs time)
    buffer = io.StringIO()
    with contextlib.redirect_stderr(buffer):
        for e in chain:
            e.__traceback__ = None            # the frames go, and h5py's objects in them
        gc.collect()
    if buffer.getvalue():
        logging.getLogger("mitori").debug("while freeing the failed command's objects: %s", buffer.getvalue())


def _internal(exc: BaseException) -> int:
    """An exception nobody anticipated: a bug, said as one line; the traceback with -v."""
    logging.getLogger("mitori").info("traceback of the internal error", exc_info=exc)
    where = f" ({exc.filename})" if isinstance(exc, OSError) and exc.filename else ""
    text = f"internal error: {type(exc).__name__}: {exc}{where}"
    return _fail(exc, EXIT_INPUT, f"{text[:300]} (a bug in mitori; rerun with -v for the traceback and report it)")


def _on_signal(signum, frame):
    """Ctrl+C and SIGTERM alike: record it (:mod:`base.interrupts`), then unwind through every ``finally``, so
    temporary files go and a teaching set stays as it was."""
    interrupts.note(signum)
    raise KeyboardInterrupt


@contextlib.contextmanager
def _interruptible():
    """SIGINT and SIGTERM raise KeyboardInterrupt for the duration (the previous handlers restored after).

    Even when the process inherited SIGINT ignored: a shell starts background jobs with SIGINT ignored, and
    Python then leaves it so, which made `mitori annotate` unstoppable. SIGTERM (``kill``, a scheduler ending a
    job) would otherwise end the process at once, skipping the clean-up of temporary files and workers."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler if handler is not None else signal.SIG_DFL)


def _dispatch(args) -> int:
    """Run the command; every failure becomes one line on stderr and an exit code."""
    try:
        return int(args.run(args) or 0)
    except MitoriError as exc:
        return _fail(exc, exc.exit_code)
    except MemoryError as exc:
        return _fail(exc, EXIT_INPUT, "out of memory: an input asks for more than this machine has (a huge frame "
                                      "number, array or file?)")
    except RecursionError as exc:
        return _fail(exc, EXIT_INPUT, "an input is nested too deeply to read")
    except OverflowError as exc:
        return _fail(exc, EXIT_INPUT, f"a number in the input is too large ({exc})")
    except (OSError, RuntimeError) as exc:  # the file system, or h5py/HDF5 (RuntimeError on a full disk)
        text = os_failure(exc)
        return _internal(exc) if text is None else _fail(exc, EXIT_INPUT, text)
    except ValueError as exc:  # bad input: stages raise ValueError
        return _fail(exc, EXIT_INPUT)
    except KeyboardInterrupt:
        signum = interrupts.last_signal()
        print("mitori: interrupted" + (" (SIGTERM)" if signum == signal.SIGTERM else ""), file=sys.stderr)
        return 128 + int(signum)
    except Exception as exc:  # noqa: BLE001 - the one place every unanticipated failure is turned into a line
        return _internal(exc)


@contextlib.contextmanager
def _quiet_library_finalizers():
    """Keep h5py's "Exception ignored in ObjectID._dealloc" tracebacks off stderr: after a write failed on a full
    disk, every later attempt of HDF5 to close that file fails the same way, from a destructor, where nothing
    can catch it. The failure was already reported as one line; the details go to the -vv log. Other
    unraisable exceptions are shown as Python shows them."""
    previous, previous_excepthook = sys.unraisablehook, sys.excepthook

    def hook(unraisable):
        where = f"{getattr(unraisable.object, '__qualname__', '')} {unraisable.object!r}"
        if isinstance(unraisable.exc_value, (OSError, RuntimeError)) and ("h5py" in where or "_dealloc" in where):
            logging.getLogger("mitori").debug("ignored in %s: %s", where, unraisable.exc_value)
            return
        previous(unraisable)

    def excepthook(kind, value, tb):     # Cython prints a destructor's exception through sys.excepthook
        last = tb
        while last is not None and last.tb_next is not None:
            last = last.tb_next
        if last is not None and "h5py" in last.tb_frame.f_code.co_filename and issubclass(
                kind, (OSError, RuntimeError)):
            logging.getLogger("mitori").debug("ignored in h5py's destructor: %s", value)
            return
        previous_excepthook(kind, value, tb)

    sys.unraisablehook, sys.excepthook = hook, excepthook
    try:
        yield
    finally:
        sys.unraisablehook, sys.excepthook = previous, previous_excepthook


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit code."""
    with _interruptible(), _quiet_library_finalizers():
        parser = _parser()
        args = parser.parse_args(argv)
        _configure_logging(args.verbose)
        return _dispatch(args)

"""Named errors shared by every stage.

Each error knows the exit code the CLI should use: 2 for usage and configuration problems (run configs,
calibration files), 1 for bad input data and processing failures. Messages name the file (or argument), what
was expected and what was found.
"""

from __future__ import annotations

import os

#: Exit codes of the CLI: 0 success, 2 usage and configuration errors, 1 input and processing errors.
EXIT_OK, EXIT_INPUT, EXIT_USAGE = 0, 1, 2


class MitoriError(Exception):
    """Base of mitori's user-facing errors; ``exit_code`` is what the CLI exits with."""

    exit_code = EXIT_INPUT

    def __init__(self, message: str, path: str | os.PathLike | None = None):
        self.path = None if path is None else os.fspath(path)
        self.detail = message
        super().__init__(message if path is None else f"{self.path}: {message}")


class InputError(MitoriError, ValueError):
    """Malformed or unusable input data (keypoints, annotations, teaching sets, images)."""

    exit_code = EXIT_INPUT


class NotFoundError(InputError, KeyError):
    """A named item (a motion, a camera) that the file does not have."""

    __str__ = Exception.__str__  # not KeyError's quoted repr


class ConfigError(MitoriError, ValueError):
    """A run config, calibration file or command-line setting that is wrong; exit code 2."""

    exit_code = EXIT_USAGE


class ShapeError(ValueError):
    """An array argument with the wrong shape; says what was expected and what was given."""

    def __init__(self, name: str, expected: str, got: tuple[int, ...]):
        super().__init__(f"{name}: expected shape {expected}, got {tuple(got)}")


_NO_SPACE, _TOO_LARGE = "no space left on device", "file too large (the file-size limit, ulimit -f?)"


def one_line(text: str) -> str:
    """``text`` on one line (HDF5 and some parsers put newlines in their messages)."""
    return " ".join(str(text).split())


def os_failure(exc: BaseException) -> str | None:
    """One line for a failure of the file system or of HDF5 (which raises RuntimeError or OSError carrying the
    C library's errno in its text), naming the file where known; None for a RuntimeError that is not one."""
    reason = os_reason(exc)
    where = f"{exc.filename}: " if isinstance(exc, OSError) and exc.filename else ""
    return None if reason is None else where + reason


def os_reason(exc: BaseException) -> str | None:
    """:func:`os_failure` without the file name."""
    text = str(exc)
    errno_ = getattr(exc, "errno", None)
    if errno_ == 28 or "errno = 28" in text or "No space left" in text:
        return _NO_SPACE
    if errno_ == 27 or "errno = 27" in text or "File too large" in text:
        return _TOO_LARGE
    if isinstance(exc, OSError):
        return exc.strerror if exc.strerror else one_line(text)[:300]
    if "HDF5" in text or "errno =" in text or "H5" in text or "Unable to" in text:
        return f"HDF5 error: {one_line(text)[:300]}"
    return None


def disk_full(exc: BaseException) -> bool:
    """Whether ``exc`` says the disk is full or the file-size limit was reached."""
    return os_reason(exc) in (_NO_SPACE, _TOO_LARGE)

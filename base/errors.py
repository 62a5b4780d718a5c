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

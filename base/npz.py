"""Reading NPZ archives with errors that name the file and the problem."""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

import numpy as np

from base.errors import InputError


def read_npz(path: str | os.PathLike, required: tuple[str, ...]) -> dict[str, np.ndarray]:
    """All arrays of an ``.npz`` file (no pickles), checking that ``required`` keys are present.

    Raises:
        FileNotFoundError: no such file.
        InputError: not an NPZ archive, truncated, pickled objects, or a missing key.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: file not found")
    try:
        with np.load(path, allow_pickle=False) as npz:
            data = {k: npz[k] for k in npz.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise InputError(f"not a readable .npz archive ({exc})", path) from None
    missing = [k for k in required if k not in data]
    if missing:
        raise InputError(f"missing array {missing[0]!r} (required: {', '.join(required)})", path)
    return data


def names_of(data: dict, key: str, path) -> tuple[str, ...]:
    """A 1-D string array of an NPZ file as a tuple of names."""
    arr = data[key]
    if arr.ndim != 1 or arr.dtype.kind not in "US":
        raise InputError(f"{key!r} must be a 1-D array of strings, got {arr.dtype} of shape {arr.shape}", path)
    return tuple(str(s) for s in arr)


def scalar_of(data: dict, key: str, path) -> float:
    """A finite positive scalar of an NPZ file."""
    arr = data[key]
    if arr.shape != () or arr.dtype.kind not in "fiu" or not np.isfinite(arr) or arr <= 0:
        raise InputError(f"{key!r} must be a positive number, got {arr!r}", path)
    return float(arr)

"""Opening a teaching set's HDF5 file for reading: the schema it must carry and the checks before any read
(:class:`teaching.teaching_set.TeachingSet` opens every existing set through :func:`open_existing`)."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

from base.errors import InputError
from teaching.structure import check_structure

SCHEMA = "mitori.teaching"
SCHEMA_VERSION = 2
#: Schema versions this mitori reads (a version 1 file is a version 2 file whose motions share their joints).
READABLE_VERSIONS = (1, 2)


def open_existing(path: Path, shown: Path | None = None) -> h5py.File:
    """Open and validate an existing teaching set for reading (``shown``: the name for messages, default ``path``).

    Raises:
        FileNotFoundError: no such file.
        InputError: not HDF5, truncated or corrupt, not a teaching set, or another schema version.
    """
    shown = path if shown is None else shown
    if not path.is_file():
        raise FileNotFoundError(f"{shown}: teaching set not found")
    try:
        h5 = h5py.File(path, "r")
    except (OSError, RuntimeError) as exc:
        raise InputError(f"not a readable HDF5 file (truncated or corrupt?): {exc}", shown) from None
    try:
        problem = _schema_problem(h5)
        if problem:
            raise InputError(problem, shown)
        check_structure(h5, shown)
    except BaseException:
        h5.close()
        raise
    return h5


def _schema_problem(h5: h5py.File) -> str | None:
    """Why the root of ``h5`` is not a teaching set of a readable version, or None."""
    try:
        schema, version = h5.attrs.get("schema"), np.asarray(h5.attrs.get("schema_version"))
    except (OSError, RuntimeError, TypeError) as exc:
        return f"unreadable root attributes ({exc})"
    if isinstance(schema, bytes):
        schema = schema.decode("utf-8", "replace")
    if schema != SCHEMA or "motions" not in h5:
        return "not a mitori teaching set (no 'schema' attribute or /motions group)"
    if version.shape != () or version.dtype.kind not in "iu" or int(version) not in READABLE_VERSIONS:
        return (f"schema version {version.tolist()} is not supported (this mitori reads versions "
                f"{', '.join(map(str, READABLE_VERSIONS))})")
    return None

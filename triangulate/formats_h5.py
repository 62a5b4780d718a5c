"""Motion3D as an HDF5 file: one group, the same layout as a teaching-set motion (metres, world axes)."""

from __future__ import annotations

import os

import h5py
import numpy as np

from base.errors import InputError
from base.files import atomic_path
from triangulate.motion import Motion3D

SCHEMA = "mitori.motion"
SCHEMA_VERSION = 1


def write_motion_h5(motion: Motion3D, path: str | os.PathLike, **quality: np.ndarray) -> None:
    """Write ``/motion/{xyz (F, J, 3), joint_names}`` with attrs fps, units, name, plus optional quality arrays."""
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as h5:
        h5.attrs.update(schema=SCHEMA, schema_version=SCHEMA_VERSION)
        g = h5.create_group("motion")
        g.create_dataset("xyz", data=motion.xyz, compression="gzip", shuffle=True)
        g.create_dataset("joint_names", data=np.array(motion.joint_names, dtype=h5py.string_dtype()))
        g.attrs.update(fps=motion.fps, units="m", name=motion.name)
        for key, value in quality.items():
            g.create_dataset(f"quality/{key}", data=value)


def read_motion_h5(path: str | os.PathLike) -> Motion3D:
    """Read a motion HDF5 written by :func:`write_motion_h5`."""
    try:
        h5 = h5py.File(path, "r")
    except OSError as exc:
        raise InputError(f"not a readable HDF5 file (truncated or corrupt?): {exc}", path) from None
    with h5:
        if h5.attrs.get("schema") != SCHEMA or "motion" not in h5:
            raise InputError("not a mitori motion file (no 'schema' attribute or /motion group)", path)
        if h5.attrs.get("schema_version") != SCHEMA_VERSION:
            raise InputError(f"motion schema version {h5.attrs.get('schema_version')} is not supported", path)
        g = h5["motion"]
        missing = [k for k in ("xyz", "joint_names") if k not in g] + [a for a in ("fps",) if a not in g.attrs]
        if missing:
            raise InputError(f"/motion is missing {missing}", path)
        try:
            names = tuple(s.decode() if isinstance(s, bytes) else str(s) for s in g["joint_names"][()])
            return Motion3D(g["xyz"][()], names, float(g.attrs["fps"]), str(g.attrs.get("name", "motion")))
        except (ValueError, OSError) as exc:
            raise InputError(f"/motion is damaged: {exc}", path) from None


def read_quality_h5(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """The ``/motion/quality/<key>`` arrays of a motion HDF5 (``{}`` when it has none)."""
    try:
        with h5py.File(path, "r") as h5:
            group = h5.get("motion/quality")
            return {} if group is None else {k: group[k][()] for k in group}
    except (OSError, KeyError, TypeError) as exc:
        raise InputError(f"/motion/quality is damaged: {exc}", path) from None

"""Teaching sets: 3D motions in one HDF5 file with a versioned schema.

Layout (schema version 1)::

    /                      attrs: schema = "mitori.teaching", schema_version = 1, mitori_version
    /motions/<name>/       attrs: fps, units = "m", provenance (JSON text)
        xyz                (K, J, 3) float64, chunked, gzip: the kept frames, metres
        frame_index        (K,) int64: original frame number of each kept frame (after duplicate removal)
        joint_names        (J,) UTF-8 strings

Writes never touch the file in place: opening for appending works on a temporary copy beside it, which is
renamed over the original when the ``with`` block ends without error. An interrupted or failed append leaves
the previous file intact, and readers of the old file are never disturbed.
"""

from __future__ import annotations

import json
import logging
import os
import re
import shutil
from pathlib import Path

import h5py
import numpy as np

from capture.errors import InputError
from capture.fileio import AtomicFile, package_version
from teaching.library import Library
from triangulate.motion import Motion3D

log = logging.getLogger(__name__)

SCHEMA = "mitori.teaching"
SCHEMA_VERSION = 1
_NAME = re.compile(r"^[A-Za-z0-9_.\-]+$")


class TeachingSet:
    """A teaching-set file opened for reading (``mode="r"``), appending (``"a"``, created if missing) or
    writing anew (``"w"``, replacing any existing file).

    Use as a context manager; a write is committed (atomically) when the block exits without error.

    Raises (on open):
        FileNotFoundError: reading a file that does not exist.
        InputError: not an HDF5 file, truncated or corrupt, or not a mitori teaching set of this schema version.
    """

    def __init__(self, path: str | os.PathLike, mode: str = "r"):
        if mode not in ("r", "a", "w"):
            raise ValueError(f"mode must be 'r', 'a' or 'w', got {mode!r}")
        self.path, self.mode = Path(path), mode
        self._atomic = None
        if mode == "r":
            self._h5 = self._open_existing(self.path)
            return
        self._atomic = AtomicFile(self.path)
        try:
            self._h5 = self._start_write(self.path if mode == "a" else None, self._atomic.tmp)
        except BaseException:
            self._atomic.abort()
            raise

    @classmethod
    def _start_write(cls, path: Path | None, tmp: Path) -> h5py.File:
        """Open a working copy of ``path`` (or a new empty set when ``path`` is None or missing) at ``tmp``."""
        if path is not None and path.exists():
            cls._open_existing(path).close()  # validate before copying
            shutil.copyfile(path, tmp)
            return h5py.File(tmp, "r+")
        h5 = h5py.File(tmp, "w")
        h5.attrs.update(schema=SCHEMA, schema_version=SCHEMA_VERSION, mitori_version=package_version())
        h5.create_group("motions")
        return h5

    @staticmethod
    def _open_existing(path: Path) -> h5py.File:
        """Open and validate an existing teaching set for reading."""
        if not path.is_file():
            raise FileNotFoundError(f"{path}: teaching set not found")
        try:
            h5 = h5py.File(path, "r")
        except OSError as exc:
            raise InputError(f"not a readable HDF5 file (truncated or corrupt?): {exc}", path) from None
        schema, version = h5.attrs.get("schema"), h5.attrs.get("schema_version")
        if schema != SCHEMA or "motions" not in h5:
            h5.close()
            raise InputError("not a mitori teaching set (no 'schema' attribute or /motions group)", path)
        if version != SCHEMA_VERSION:
            h5.close()
            raise InputError(f"schema version {version} is not supported (this mitori reads version "
                             f"{SCHEMA_VERSION})", path)
        return h5

    def __enter__(self) -> "TeachingSet":
        return self

    def __exit__(self, exc_type, exc, tb):
        self.close(commit=exc_type is None)

    def close(self, commit: bool = True) -> None:
        """Close the file; in append mode, ``commit`` renames the new file over the old one."""
        if self._h5 is None:
            return
        self._h5.close()
        self._h5 = None
        if self._atomic is not None:
            if commit:
                self._atomic.commit()
            self._atomic.abort()

    @property
    def motion_names(self) -> tuple[str, ...]:
        """Motion names in the order they were added."""
        group = self._h5["motions"]
        return tuple(sorted(group, key=lambda n: group[n].attrs.get("order", 0)))

    def add_motion(self, motion: Motion3D, frame_index: np.ndarray | None = None,
                   provenance: dict | None = None) -> None:
        """Append ``motion`` (its frames as kept; ``frame_index`` maps them to original frames).

        Raises:
            ValueError: read-only set, a bad or duplicate name, different joint names from the set's motions,
                a zero-frame or all-NaN motion, or a ``frame_index`` of the wrong length.
        """
        if self.mode == "r":
            raise ValueError(f"{self.path}: teaching set is open read-only")
        if not _NAME.match(motion.name):
            raise ValueError(f"motion name {motion.name!r} must use letters, digits, '_', '-', '.' only")
        if motion.name in self._h5["motions"]:
            raise ValueError(f"{self.path}: a motion called {motion.name!r} already exists")
        if motion.n_frames == 0 or not np.isfinite(motion.xyz).any():
            raise ValueError(f"motion {motion.name!r} has no frames with finite joints")
        names = self.motion_names
        if names and self._joint_names(names[0]) != motion.joint_names:
            raise ValueError(f"motion {motion.name!r} joint names differ from the teaching set's")
        frame_index = np.arange(motion.n_frames) if frame_index is None else np.asarray(frame_index, int)
        if frame_index.shape != (motion.n_frames,):
            raise ValueError(f"frame_index must have shape ({motion.n_frames},), got {frame_index.shape}")
        g = self._h5["motions"].create_group(motion.name)
        g.create_dataset("xyz", data=motion.xyz, chunks=(min(motion.n_frames, 1024),) + motion.xyz.shape[1:],
                         compression="gzip", shuffle=True)
        g.create_dataset("frame_index", data=frame_index.astype(np.int64))
        g.create_dataset("joint_names", data=np.array(motion.joint_names, dtype=h5py.string_dtype()))
        g.attrs.update(fps=motion.fps, units="m", order=len(names),
                       provenance=json.dumps(provenance or {}, sort_keys=True, default=str))
        log.info("added motion %r (%d frames) to %s", motion.name, motion.n_frames, self.path)

    def _group(self, name: str) -> h5py.Group:
        if name not in self._h5["motions"]:
            raise KeyError(f"{self.path}: no motion {name!r}; motions are {list(self.motion_names)}")
        return self._h5["motions"][name]

    def _joint_names(self, name: str) -> tuple[str, ...]:
        return tuple(s.decode() if isinstance(s, bytes) else str(s) for s in self._group(name)["joint_names"][()])

    def read_motion(self, name: str) -> tuple[Motion3D, np.ndarray, dict]:
        """Motion ``name`` as stored: ``(Motion3D, frame_index (K,), provenance dict)``.

        Raises:
            InputError: missing datasets or inconsistent shapes in the file.
        """
        g = self._group(name)
        missing = [k for k in ("xyz", "frame_index", "joint_names") if k not in g]
        if missing or "fps" not in g.attrs:
            raise InputError(f"motion {name!r} is missing {missing or ['fps attribute']}", self.path)
        try:
            motion = Motion3D(g["xyz"][()], self._joint_names(name), float(g.attrs["fps"]), name)
        except (ValueError, OSError) as exc:
            raise InputError(f"motion {name!r} is damaged: {exc}", self.path) from None
        frame_index = g["frame_index"][()]
        if frame_index.shape != (motion.n_frames,):
            raise InputError(f"motion {name!r}: frame_index has shape {frame_index.shape}, "
                             f"expected ({motion.n_frames},)", self.path)
        return motion, frame_index, json.loads(g.attrs.get("provenance", "{}"))

    def library(self) -> Library:
        """All motions as one :class:`Library` for matching.

        Raises:
            InputError: an empty teaching set, or motions with different joint names.
        """
        names = self.motion_names
        if not names:
            raise InputError("teaching set holds no motions", self.path)
        read = [self.read_motion(n) for n in names]
        joints = read[0][0].joint_names
        if any(m.joint_names != joints for m, _, _ in read):
            raise InputError("motions have different joint names", self.path)
        return Library.from_motions([m for m, _, _ in read], [fi for _, fi, _ in read])

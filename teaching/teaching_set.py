"""Teaching sets: 3D motions in one HDF5 file with a versioned schema (documented in docs/teaching_set.md).

Layout (schema version 2)::

    /                      attrs: schema = "mitori.teaching", schema_version = 2, mitori_version
    /motions/<name>/       attrs: fps, units = "m", order, original_frames, provenance (JSON), metadata (JSON)
        xyz                (K, J, 3) float64, chunked, gzip: the kept frames, metres
        frame_index        (K,) int64: original frame number of each kept frame (after duplicate removal)
        joint_names        (J,) UTF-8 strings: this motion's joints (motions of a set may have different ones)
        quality/<key>      optional (K, J) per-joint quality from triangulation (e.g. reproj_error_px)

Version 1 had the same layout with the same joint names in every motion; version 1 files are read as they are,
and written as version 2 by any change (``mitori teach migrate`` rewrites one without changing anything else).

Writes never touch the file in place: a writer takes an exclusive lock (``.<name>.lock`` beside the file, through
``filelock``),
works on a temporary copy, and renames it over the original when the ``with`` block ends without error. An
interrupted, failed or killed write leaves the previous file intact, and readers are never disturbed: a reader
that opened the old file keeps reading it.
"""

from __future__ import annotations

import json
import logging
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np
from filelock import FileLock, Timeout

from base import interrupts
from base.config import NAME_PATTERN
from base.errors import InputError, NotFoundError, disk_full, one_line
from base.files import AtomicFile, package_version, parse_document, write_failure
from base.outputs import resolve_output
from teaching.h5file import SCHEMA, SCHEMA_VERSION, open_existing
from teaching.library import Library, union_joints
from triangulate.motion import Motion3D

log = logging.getLogger(__name__)

_NAME = re.compile(NAME_PATTERN)
_CHUNK_FRAMES = 1024


@dataclass(frozen=True, eq=False)
class StoredMotion:
    """A motion as stored: its kept frames and everything recorded with it."""

    motion: Motion3D
    frame_index: np.ndarray                       # (K,) original frame numbers of the kept frames
    original_frames: int                          # frames before duplicate removal
    provenance: dict = field(default_factory=dict)
    metadata: dict = field(default_factory=dict)
    quality: dict = field(default_factory=dict)   # key -> (K, J) array


def _text(value) -> str:
    """An HDF5 string attribute as text (h5py gives bytes or str); TypeError for anything else."""
    if isinstance(value, bytes):
        return value.decode("utf-8")
    if not isinstance(value, str):
        raise TypeError(f"expected a JSON string attribute, got {type(value).__name__}")
    return value


def check_motion_name(name: str) -> str:
    """``name`` if it is a valid motion name (letters, digits, ``_ - .``), else ValueError."""
    if not _NAME.match(name):
        raise ValueError(f"motion name {name!r} must use letters, digits, '_', '-', '.' only")
    return name


#: How long a writer waits for another writer of the same set to finish before giving up, seconds.
LOCK_WAIT_S = 30.0


class _WriterLock:
    """An exclusive lock file beside the resolved ``path`` (``filelock``: flock on POSIX, msvcrt on Windows,
    released by the OS when a writer dies), so a writer through a symlink and one through the real name exclude
    each other. A second writer waits up to :data:`LOCK_WAIT_S` for the first; taking the lock also clears the
    temporary files a killed writer left, saying so."""

    def __init__(self, path: Path, shown: Path):
        self.lock = FileLock(path.parent / f".{path.name}.lock", timeout=0)
        try:
            self.lock.acquire(timeout=0)
        except Timeout:
            log.warning("%s: another process is writing this teaching set; waiting up to %g s", shown, LOCK_WAIT_S)
            try:
                self.lock.acquire(timeout=LOCK_WAIT_S)
            except Timeout:
                raise InputError(f"another process has been writing this teaching set for over {LOCK_WAIT_S:g} s; "
                                 "try again when it is done", shown) from None
        for stale in sorted(path.parent.glob(f".{path.name}.*.tmp")):
            log.warning("%s: an earlier writer was interrupted (killed?); removed its temporary file %s (the set "
                        "itself is the last complete version)", shown, stale.name)
            stale.unlink(missing_ok=True)  # we hold the lock, so no live writer owns it

    def release(self) -> None:
        self.lock.release()


class TeachingSet:
    """A teaching-set file opened for reading (``mode="r"``), appending (``"a"``, created if missing) or
    writing anew (``"w"``, replacing any existing file).

    Use as a context manager; a write is committed (atomically) when the block exits without error.

    Raises (on open):
        FileNotFoundError: reading a file that does not exist.
        InputError: not an HDF5 file, truncated or corrupt, not a mitori teaching set of this schema version,
            or (writing) another process is writing it.
    """

    def __init__(self, path: str | os.PathLike, mode: str = "r"):
        if mode not in ("r", "a", "w"):
            raise ValueError(f"mode must be 'r', 'a' or 'w', got {mode!r}")
        self.path, self.mode = Path(path), mode
        self._atomic = self._lock = self._h5 = None
        self._removed = False
        self._order_cache: dict[str, int] | None = None
        self._joints_cache: tuple[str, ...] | None = None
        if mode == "r":
            self._h5 = open_existing(self.path)
            return
        real = resolve_output(self.path)        # the real file behind a symlink; devices and hard links refused
        real.parent.mkdir(parents=True, exist_ok=True)
        self._lock = _WriterLock(real, self.path)
        self._interrupts = interrupts.count()
        try:
            self._atomic = AtomicFile(real)
            self._h5 = self._start_write(real if mode == "a" else None, self._atomic.tmp, self.path)
        except BaseException as exc:
            self._abort()
            if isinstance(exc, (OSError, RuntimeError)) and disk_full(exc):
                raise write_failure(exc, self.path) from exc
            raise

    @staticmethod
    def _start_write(path: Path | None, tmp: Path, shown: Path) -> h5py.File:
        """A new set at ``tmp`` holding a copy of every motion of ``path`` (when given and present)."""
        h5 = h5py.File(tmp, "w")
        h5.attrs.update(schema=SCHEMA, schema_version=SCHEMA_VERSION, mitori_version=package_version())
        h5.create_group("motions")
        if path is not None and path.exists():
            with open_existing(path, shown) as src:
                for name in src["motions"]:
                    src.copy(src["motions"][name], h5["motions"], name=name)
        return h5

    def __enter__(self) -> "TeachingSet":
        return self

    def __exit__(self, exc_type, exc, tb):
        try:
            self.close(commit=exc_type is None)
        except (OSError, RuntimeError) as failure:   # a full disk while committing: the old file stays
            raise write_failure(failure, self.path) from failure
        if isinstance(exc, (OSError, RuntimeError)) and self.mode != "r" and disk_full(exc):
            raise write_failure(exc, self.path) from exc

    def _abort(self) -> None:
        h5, self._h5 = self._h5, None
        if h5 is not None:
            try:
                h5.close()
            except (OSError, RuntimeError):  # a full disk fails the close too; the temporary file goes anyway
                if self._atomic is None:
                    raise
        if self._atomic is not None:
            self._atomic.abort()
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    def close(self, commit: bool = True) -> None:
        """Close the file; when writing, ``commit`` renames the new file over the old one."""
        if self._h5 is None:
            return
        try:
            if self._atomic is not None and commit:
                if interrupts.since(self._interrupts):  # an interrupt lost in library code must not commit
                    raise KeyboardInterrupt
                if self._removed:
                    self._repack()
                h5, self._h5 = self._h5, None
                h5.close()                           # may fail on a full disk: nothing is committed then
                self._atomic.commit()
        finally:
            self._abort()

    def _repack(self) -> None:
        """Copy the working file into a fresh one: HDF5 never gives back the space of deleted groups."""
        fresh = AtomicFile(self._atomic.path)
        try:
            with h5py.File(fresh.tmp, "w") as out:
                out.attrs.update(self._h5.attrs)
                self._h5.copy(self._h5["motions"], out, name="motions")
        except BaseException:
            fresh.abort()
            raise
        self._h5.close()
        os.replace(fresh.tmp, self._atomic.tmp)
        self._h5 = h5py.File(self._atomic.tmp, "r+")

    def _writable(self) -> h5py.Group:
        if self.mode == "r":
            raise ValueError(f"{self.path}: teaching set is open read-only")
        return self._h5["motions"]

    def _orders(self) -> dict[str, int]:
        """``{motion: order}``, read once per open file and kept up to date by the writing methods."""
        if self._order_cache is None:
            group = self._h5["motions"]
            self._order_cache = {n: int(group[n].attrs.get("order", 0)) for n in group}
        return self._order_cache

    @property
    def motion_names(self) -> tuple[str, ...]:
        """Motion names in the order they were added."""
        orders = self._orders()
        return tuple(sorted(orders, key=orders.get))

    @property
    def joint_names(self) -> tuple[str, ...] | None:
        """Every joint some motion of the set has (see :func:`teaching.library.union_joints`), or None while empty."""
        if self._joints_cache is None and self._orders():
            self._joints_cache = union_joints([self._joint_names(n) for n in self.motion_names])
        return self._joints_cache

    @property
    def schema_version(self) -> int:
        """The file's schema version as opened (a version 1 file stays 1 until written)."""
        return int(self._h5.attrs.get("schema_version", SCHEMA_VERSION))

    def _group(self, name: str) -> h5py.Group:
        if name not in self._h5["motions"]:
            raise NotFoundError(f"no motion {name!r}; motions are {list(self.motion_names)}", self.path)
        return self._h5["motions"][name]

    def _joint_names(self, name: str) -> tuple[str, ...]:
        g = self._group(name)
        if "joint_names" not in g:
            raise InputError(f"motion {name!r} is missing ['joint_names']", self.path)
        return tuple(s.decode() if isinstance(s, bytes) else str(s) for s in g["joint_names"][()])

    def add_motion(self, motion: Motion3D, frame_index: np.ndarray | None = None, provenance: dict | None = None,
                   metadata: dict | None = None, quality: dict | None = None,
                   original_frames: int | None = None) -> None:
        """Append ``motion`` (its frames as kept; ``frame_index`` maps them to original frames).

        Args:
            motion: ``(K, J, 3)`` metres, its own joints (named canonically, see :mod:`teaching.names`).
            frame_index: ``(K,)`` increasing original frame numbers; default ``0..K-1``.
            provenance: source files and hashes, calibration, config, version (JSON-safe).
            metadata: free-form (athlete, motion type, date, notes; JSON-safe).
            quality: ``{key: (K, J) array}`` per-joint quality from triangulation.
            original_frames: frames before duplicate removal; default ``frame_index[-1] + 1``.

        Raises:
            ValueError: read-only set, a bad or duplicate name, a zero-frame or all-NaN motion, or a
                ``frame_index``/``quality`` of the wrong shape.
        """
        group = self._writable()
        check_motion_name(motion.name)
        if motion.name in group:
            raise ValueError(f"{self.path}: a motion called {motion.name!r} already exists")
        if motion.n_frames == 0 or not np.isfinite(motion.xyz).any():
            raise ValueError(f"motion {motion.name!r} has no frames with finite joints")
        frame_index = np.arange(motion.n_frames) if frame_index is None else np.asarray(frame_index, np.int64)
        if frame_index.shape != (motion.n_frames,) or np.any(np.diff(frame_index) <= 0) or frame_index.min() < 0:
            raise ValueError(f"frame_index must be {motion.n_frames} increasing frame numbers >= 0")
        quality = {k: np.asarray(v, float) for k, v in (quality or {}).items()}
        bad = [k for k, v in quality.items() if v.shape != motion.xyz.shape[:2]]
        if bad:
            raise ValueError(f"quality {bad[0]!r} must have shape {motion.xyz.shape[:2]}")
        self._write_group(group, motion, frame_index, provenance or {}, metadata or {}, quality,
                          int(original_frames if original_frames is not None else frame_index[-1] + 1))
        self._joints_cache = None
        log.info("added motion %r (%d frames) to %s", motion.name, motion.n_frames, self.path)

    def _write_group(self, group, motion, frame_index, provenance, metadata, quality, original_frames,
                     order=None) -> None:
        g = group.create_group(motion.name)
        chunks = (min(motion.n_frames, _CHUNK_FRAMES),) + motion.xyz.shape[1:]
        g.create_dataset("xyz", data=motion.xyz, chunks=chunks, compression="gzip", shuffle=True)
        g.create_dataset("frame_index", data=frame_index)
        g.create_dataset("joint_names", data=np.array(motion.joint_names, dtype=h5py.string_dtype()))
        for key, value in quality.items():
            g.create_dataset(f"quality/{key}", data=value, compression="gzip", shuffle=True)
        orders = self._orders()
        order = 1 + max(orders.values(), default=-1) if order is None else order
        orders[motion.name] = order
        g.attrs.update(fps=motion.fps, units="m", order=order,
                       original_frames=original_frames,
                       provenance=json.dumps(provenance, sort_keys=True, default=str),
                       metadata=json.dumps(metadata, sort_keys=True, default=str))

    def remove_motion(self, name: str) -> None:
        """Delete motion ``name`` (KeyError if absent)."""
        self._group(name)
        orders = self._orders()
        del self._writable()[name]
        del orders[name]
        self._joints_cache = None
        self._removed = True

    def rename_motion(self, old: str, new: str) -> None:
        """Rename motion ``old`` to ``new``, keeping its place in the order."""
        group = self._writable()
        self._group(old)
        check_motion_name(new)
        if new in group:
            raise ValueError(f"{self.path}: a motion called {new!r} already exists")
        orders = self._orders()
        group.move(old, new)
        orders[new] = orders.pop(old)
        self._joints_cache = None

    def replace_motion(self, stored: StoredMotion) -> None:
        """Overwrite a motion with ``stored`` (same name; e.g. after duplicate removal), keeping its order."""
        group = self._writable()
        self._group(stored.motion.name)
        order = self._orders().pop(stored.motion.name)
        del group[stored.motion.name]
        self._removed = True
        self._write_group(group, stored.motion, np.asarray(stored.frame_index, np.int64), stored.provenance,
                          stored.metadata, stored.quality, stored.original_frames, order)

    def read_motion(self, name: str) -> StoredMotion:
        """Motion ``name`` as stored.

        Raises:
            KeyError: no such motion.
            InputError: missing datasets or inconsistent shapes in the file (names the file and motion).
        """
        g = self._group(name)
        missing = [k for k in ("xyz", "frame_index", "joint_names") if k not in g]
        missing += [a for a in ("fps",) if a not in g.attrs]
        if missing:
            raise InputError(f"motion {name!r} is missing {missing}", self.path)
        try:
            motion = Motion3D(g["xyz"][()], self._joint_names(name), float(g.attrs["fps"]), name)
            frame_index = g["frame_index"][()]
            quality = {k: v[()] for k, v in g["quality"].items()} if "quality" in g else {}
            extras = {k: parse_document(_text(g.attrs.get(k, "{}")), "json", self.path) for k in ("provenance",
                                                                                                 "metadata")}
        except (ValueError, OSError, RuntimeError, TypeError, KeyError) as exc:
            raise InputError(f"motion {name!r} is damaged: {one_line(exc)}", self.path) from None
        if frame_index.shape != (motion.n_frames,):
            raise InputError(f"motion {name!r}: frame_index has shape {frame_index.shape}, "
                             f"expected ({motion.n_frames},)", self.path)
        bad = [k for k, v in quality.items() if v.shape != motion.xyz.shape[:2]]
        if bad:
            raise InputError(f"motion {name!r}: quality {bad[0]!r} has shape {quality[bad[0]].shape}, expected "
                             f"{motion.xyz.shape[:2]}", self.path)
        if not all(isinstance(extras[k], dict) for k in extras):
            raise InputError(f"motion {name!r}: provenance and metadata must be JSON objects", self.path)
        original = int(g.attrs.get("original_frames", frame_index[-1] + 1 if len(frame_index) else 0))
        return StoredMotion(motion, frame_index, original, extras["provenance"], extras["metadata"], quality)

    def library(self) -> Library:
        """All motions as one :class:`Library` for matching, over the union of their joints (NaN where a motion
        lacks one; see :func:`teaching.library.union_joints`).

        Raises:
            InputError: an empty teaching set or damaged motions.
        """
        names = self.motion_names
        if not names:
            raise InputError("teaching set holds no motions", self.path)
        stored = [self.read_motion(n) for n in names]
        return Library.from_motions([s.motion for s in stored], [s.frame_index for s in stored])

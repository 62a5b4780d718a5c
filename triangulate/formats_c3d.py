"""C3D motion files through ezc3d (maintained by the pyomeca biomechanics group); millimetres in the file."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from base.errors import InputError
from base.files import atomic_path
from triangulate.motion import Motion3D

_UNIT_SCALE = {"m": 1.0, "mm": 1e-3, "cm": 1e-2}


def write_c3d(motion: Motion3D, path: str | os.PathLike) -> None:
    """Write ``motion`` as C3D points in millimetres (float storage), atomically; NaN joints get residual -1."""
    import ezc3d

    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [float(motion.fps)]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = list(motion.joint_names)
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    points = np.ones((4, len(motion.joint_names), motion.n_frames))
    points[:3] = motion.xyz.transpose(2, 1, 0) * 1000.0
    c3d["data"]["points"] = points
    c3d.add_parameter("POINT", "MITORI_NAME", [motion.name])
    with atomic_path(path) as tmp:
        own = tmp.with_suffix(".c3d")  # ezc3d appends ".c3d" to any other name
        try:
            c3d.write(str(own))
            _check_written(own, motion.n_frames, len(motion.joint_names))
            own.replace(tmp)
        finally:
            own.unlink(missing_ok=True)


def _check_written(path: Path, n_frames: int, n_points: int) -> None:
    """Refuse a C3D file that ezc3d wrote short: ezc3d ignores write errors (a full disk, the file-size limit),
    so the file is checked before it is moved into place: its header (the data section's first block and, below
    65535 frames, the frame count) and its size (the float point data: 4 values of 4 bytes per point and frame).

    Raises:
        OSError: the file is short, with the likely reason (EFBIG at the file-size limit, else ENOSPC when the
            file system is nearly full, else EIO), which :func:`base.files.atomic_path` reports naming the file.
    """
    size = path.stat().st_size if path.exists() else 0
    with open(path, "rb") if size else open(os.devnull, "rb") as fh:
        header = fh.read(512)
    complete = len(header) == 512 and header[1] == 0x50
    if complete:
        data_block = int.from_bytes(header[16:18], "little")
        complete = size >= (data_block - 1) * 512 + n_frames * n_points * 16
    if complete and n_frames < 0xFFFF:
        complete = _header_frame_count(path) == n_frames
    if not complete:
        raise _short_write(path, size)


def _short_write(path: Path, size: int) -> OSError:
    import errno

    try:
        import resource
    except ImportError:                           # not on POSIX: no file-size limit to blame
        limit = None
    else:
        limit = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
        limit = None if limit == resource.RLIM_INFINITY else limit
    if limit is not None and size >= limit:
        code = errno.EFBIG
    else:
        fs = os.statvfs(path.parent)
        code = errno.ENOSPC if fs.f_bavail * fs.f_frsize < (1 << 20) else errno.EIO
    return OSError(code, f"{os.strerror(code)} (the C3D file came out short: {size} bytes)", str(path))


def _header_frame_count(path) -> int | None:
    """Frames the C3D header promises (words 4-5: first and last frame), or None past its 16-bit range.

    ezc3d silently reads what a truncated file still holds and rewrites its header to match, so the promise is
    read from the raw bytes. Byte order: the parameter section's processor type (84 Intel, 85 DEC: little
    endian; 86 MIPS: big endian).
    """
    with open(path, "rb") as fh:
        header = fh.read(512)
        if len(header) < 512 or header[1] != 0x50:
            return None
        fh.seek((header[0] - 1) * 512 + 3)
        processor = fh.read(1)
    order = "big" if processor == bytes([86]) else "little"
    first, last = (int.from_bytes(header[i:i + 2], order) for i in (6, 8))
    return None if last >= 0xFFFF or last < first else last - first + 1


def read_c3d(path: str | os.PathLike) -> Motion3D:
    """Read the 3D points of a C3D file into metres (per ``POINT:UNITS``), NaN where a point is invalid."""
    import ezc3d

    try:
        c3d = ezc3d.c3d(str(path))
    except (RuntimeError, OSError, ValueError) as exc:
        raise InputError(f"not a readable C3D file ({exc})", path) from None
    point = c3d["parameters"]["POINT"]
    labels = [str(s).strip() for s in point["LABELS"]["value"]]
    units = str(point["UNITS"]["value"][0]).strip() if point["UNITS"]["value"] else "mm"
    if units not in _UNIT_SCALE:
        raise InputError(f"unsupported POINT:UNITS {units!r} (expected m, cm or mm)", path)
    xyz = np.array(c3d["data"]["points"][:3], dtype=float).transpose(2, 1, 0) * _UNIT_SCALE[units]
    residuals = c3d["data"]["meta_points"]["residuals"] if "meta_points" in c3d["data"] else None
    if residuals is not None and residuals.size:
        xyz[np.asarray(residuals[0]).T < 0] = np.nan
    promised = _header_frame_count(path)
    if promised is not None and promised != xyz.shape[0]:
        raise InputError(f"truncated C3D file: the header promises {promised} frames, {xyz.shape[0]} are there", path)
    fps = float(str(np.float32(point["RATE"]["value"][0])))  # stored as float32: 59.94 reads 59.939998...
    name = str(point["MITORI_NAME"]["value"][0]) if "MITORI_NAME" in point else Path(path).stem
    try:
        return Motion3D(xyz, tuple(labels[: xyz.shape[1]]), fps, name)
    except ValueError as exc:
        raise InputError(str(exc), path) from None

"""Motion files: read and write ``Motion3D`` as TRC, CSV, C3D, HDF5 or NPZ, chosen by the file's suffix.

Units and axes are explicit at this boundary. Inside mitori a motion is in metres in the world frame of its
calibration (z up when the world is a floor board; the synthetic scenes are z up). Per format:

| format | units in the file | axes in the file |
|---|---|---|
| ``.trc`` (OpenSim) | header ``Units`` (``m`` written; ``mm``, ``cm`` read) | **y up**: (x, y, z) written (x, z, -y) |
| ``.csv`` | metres | ours |
| ``.c3d`` | the ``POINT:UNITS`` parameter (``mm`` written) | ours (C3D readers take the lab's z up) |
| ``.h5`` / ``.hdf5`` | metres | ours |
| ``.npz`` | metres | ours |
| ``.bvh`` (read only) | not stated: detected from the body, or given | detected or given (y up is usual) |

TRC is written y up unless ``y_up=False``. BVH files hold joint rotations, not positions: they are read through
forward kinematics and their skeleton's naming (:mod:`triangulate.formats_bvh`) by
:func:`triangulate.formats_import.import_motion`, which finds their units and up axis; mitori does not write them.
Missing joints are NaN in memory; TRC and CSV leave the cells empty, C3D marks them with residual -1.

NPZ and HDF5 motion files written by ``mitori triangulate`` also carry per-joint quality arrays
(``cameras_used``, ``uncertainty_mm`` per frame and joint; ``reproj_error_px`` per camera, frame and joint, NaN
for a camera the point was not triangulated from): :func:`read_motion_quality` reads them as ``(F, J)`` arrays,
the per-camera one as its mean over the cameras used.
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path

import numpy as np

from base.errors import InputError
from base.files import write_text_atomic
from triangulate.motion import Motion3D, load_motion_npz, save_motion_npz

_UNIT_SCALE = {"m": 1.0, "mm": 1e-3, "cm": 1e-2}
# OpenSim is y up: rotate our z-up world by -90 degrees about x, (x, y, z) -> (x, z, -y).
_Y_UP_FROM_Z_UP = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])
SUFFIXES = (".trc", ".csv", ".c3d", ".h5", ".hdf5", ".npz", ".bvh")
#: The quality arrays ``mitori triangulate`` writes beside a motion.
QUALITY_KEYS = ("cameras_used", "reproj_error_px", "uncertainty_mm")


def _suffix(path) -> str:
    suffix = Path(path).suffix.lower()
    if suffix not in SUFFIXES:
        raise InputError(f"unknown motion file type {suffix or '(none)'!r}; use one of {', '.join(SUFFIXES)}", path)
    return suffix


def read_motion_quality(path: str | os.PathLike, motion: Motion3D) -> dict[str, np.ndarray]:
    """The per-joint quality arrays stored with ``motion`` in its NPZ (the :data:`QUALITY_KEYS`) or HDF5 file (its
    ``/motion/quality`` group), as ``{key: (F, J)}``.

    ``(F, J)`` arrays are returned as stored; ``(C, F, J)`` per-camera ones (``reproj_error_px``) as their mean over
    the cameras triangulation used (NaN where none): :func:`used_camera_mean`. Other formats carry none: ``{}``.

    Raises:
        InputError: a quality array that is not numeric or not ``(F, J)`` / ``(C, F, J)`` for this motion.
    """
    suffix = _suffix(path)
    if suffix == ".npz":
        from base.npz import read_npz

        arrays = {k: v for k, v in read_npz(path, ()).items() if k in QUALITY_KEYS}       # other arrays: not ours
    elif suffix in (".h5", ".hdf5"):
        from triangulate.formats_h5 import read_quality_h5

        arrays = read_quality_h5(path)
    else:
        return {}
    shape = motion.xyz.shape[:2]
    out = {}
    for key, value in sorted(arrays.items()):
        value = np.asarray(value)
        if value.dtype.kind not in "biuf" or value.shape[-2:] != shape or value.ndim not in (2, 3):
            raise InputError(f"quality array {key!r} must be numeric, (F, J) = {shape} or (C, F, J), got "
                             f"{value.dtype} of shape {value.shape}", path)
        out[key] = value.astype(float)
    used = out.get("cameras_used") if out.get("cameras_used", np.zeros(0)).ndim == 2 else None
    return {k: used_camera_mean(v, used) if v.ndim == 3 else v for k, v in out.items()}


def used_camera_mean(per_camera: np.ndarray, cameras_used: np.ndarray | None = None) -> np.ndarray:
    """``(C, F, J)`` per-camera values -> ``(F, J)`` mean over the cameras used for each point.

    mitori triangulate writes NaN for the cameras it did not use, so the finite values are the used ones. Files
    from before it did hold every detecting camera's error, the dropped ones too; there the ``cameras_used`` lowest
    values are taken, which are the used ones (the robust gate drops the worst: the two agreed in every one of the
    2 500 points of the Pose2Sim demo). NaN where no camera has a value.
    """
    if cameras_used is not None:
        per_camera = np.sort(per_camera, axis=0)                                  # NaN last
    finite = np.isfinite(per_camera)
    if cameras_used is not None:
        rank = np.arange(per_camera.shape[0])[:, None, None]
        finite &= rank < np.where(np.isfinite(cameras_used), cameras_used, 0)[None]
    with np.errstate(invalid="ignore"):
        return np.where(finite, per_camera, 0.0).sum(0) / finite.sum(0)


def write_motion(motion: Motion3D, path: str | os.PathLike, y_up: bool = True) -> Path:
    """Write ``motion`` to ``path`` in the format its suffix names, atomically.

    Args:
        motion: the motion, metres, world frame.
        path: ``.trc``, ``.csv``, ``.c3d``, ``.h5``/``.hdf5`` or ``.npz``.
        y_up: TRC only: convert to OpenSim's y-up axes (default) or write the world axes unchanged.

    Raises:
        InputError: an unknown suffix.
    """
    suffix = _suffix(path)
    if suffix == ".bvh":
        raise InputError("mitori does not write BVH (joint rotations); write joint positions as .trc, .c3d, .csv, "
                         ".h5 or .npz", path)
    if suffix == ".trc":
        write_text_atomic(path, trc_text(motion, Path(path).name, y_up))
    elif suffix == ".csv":
        write_text_atomic(path, csv_text(motion))
    elif suffix == ".c3d":
        from triangulate.formats_c3d import write_c3d

        write_c3d(motion, path)
    elif suffix in (".h5", ".hdf5"):
        from triangulate.formats_h5 import write_motion_h5

        write_motion_h5(motion, path)
    else:
        save_motion_npz(motion, path)
    return Path(path)


def read_motion(path: str | os.PathLike, y_up: bool = True, name: str | None = None) -> Motion3D:
    """Read a motion file in the format its suffix names (see the module table for units and axes).

    Args:
        path: the file.
        y_up: TRC only: the file is in OpenSim's y-up axes (default) and is converted to z up.
        name: the motion's name (default: from the file, else its stem).

    Raises:
        FileNotFoundError: no such file.
        InputError: unknown suffix, malformed or truncated content; the message names the file and the problem.
    """
    suffix = _suffix(path)
    if not Path(path).is_file():
        raise FileNotFoundError(f"{path}: motion file not found")
    if suffix == ".bvh":
        raise InputError("BVH holds joint rotations whose units and axes the file does not state: import it with "
                         "triangulate.formats_import.import_motion (mitori teach add)", path)
    if suffix == ".trc":
        motion = read_trc(path, y_up)
    elif suffix == ".csv":
        motion = read_csv(path)
    elif suffix == ".c3d":
        from triangulate.formats_c3d import read_c3d

        motion = read_c3d(path)
    elif suffix in (".h5", ".hdf5"):
        from triangulate.formats_h5 import read_motion_h5

        motion = read_motion_h5(path)
    else:
        motion = load_motion_npz(path)
    if name is not None:
        motion = Motion3D(motion.xyz, motion.joint_names, motion.fps, name)
    return motion


def _fmt(v: float) -> str:
    return "" if np.isnan(v) else repr(float(v))


def trc_text(motion: Motion3D, file_name: str, y_up: bool = True) -> str:
    """The TRC (OpenSim marker file) text of ``motion``, metres."""
    xyz = motion.xyz @ _Y_UP_FROM_Z_UP.T if y_up else motion.xyz
    f, j = xyz.shape[:2]
    head = [
        f"PathFileType\t4\t(X/Y/Z)\t{file_name}",
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
        f"{motion.fps:g}\t{motion.fps:g}\t{f}\t{j}\tm\t{motion.fps:g}\t1\t{f}",
        "Frame#\tTime\t" + "\t\t\t".join(motion.joint_names) + "\t\t",
        "\t\t" + "\t".join(f"X{i}\tY{i}\tZ{i}" for i in range(1, j + 1)),
        "",
    ]
    rows = [f"{k + 1}\t{k / motion.fps!r}\t" + "\t".join(_fmt(v) for v in xyz[k].ravel()) for k in range(f)]
    return "\n".join(head + rows) + "\n"


def _numbers(cells, path, where) -> np.ndarray:
    try:
        return np.array([float(c) if c.strip() else np.nan for c in cells])
    except ValueError:
        raise InputError(f"{where}: non-numeric value in {cells!r}", path) from None


def read_trc(path: str | os.PathLike, y_up: bool = True) -> Motion3D:
    """Read a TRC marker file into metres (a file without ``Units`` is taken as metres), z up (converting from
    y up unless ``y_up=False``)."""
    motion, _ = read_trc_units(path)
    if not y_up:
        return motion
    # the inverse of the write rotation (orthogonal)
    return Motion3D(motion.xyz @ _Y_UP_FROM_Z_UP, motion.joint_names, motion.fps, motion.name)


def read_trc_units(path: str | os.PathLike) -> tuple[Motion3D, str | None]:
    """A TRC file's markers in the file's axes, in metres when its header states ``Units`` (else as written), and
    those units (None when not stated)."""
    text = Path(path).read_text(encoding="utf-8", errors="replace")
    lines = text.splitlines()
    if len(lines) < 5 or not lines[0].startswith("PathFileType"):
        raise InputError("not a TRC file (no PathFileType header)", path)
    keys, values = lines[1].split("\t"), lines[2].split("\t")
    header = dict(zip([k.strip() for k in keys], [v.strip() for v in values]))
    stated = header.get("Units") or None
    try:
        fps, n_markers = float(header["DataRate"]), int(header["NumMarkers"])
        scale = _UNIT_SCALE[stated or "m"]
    except (KeyError, ValueError) as exc:
        raise InputError(f"TRC header is missing or has a bad DataRate/NumMarkers/Units ({exc})", path) from None
    names = [n.strip() for n in lines[3].split("\t")[2:] if n.strip()]
    if len(names) != n_markers:
        raise InputError(f"TRC header names {len(names)} markers but NumMarkers is {n_markers}", path)
    rows = [ln for ln in lines[5:] if ln.strip()]
    _check_complete(rows, header.get("NumFrames"), text, path)
    data = np.full((len(rows), n_markers * 3), np.nan)
    for i, line in enumerate(rows):
        cells = line.split("\t")[2:]
        if len(cells) > 3 * n_markers and any(c.strip() for c in cells[3 * n_markers:]):
            raise InputError(f"frame row {i + 1} has more than the {3 * n_markers} coordinates of "
                             f"{n_markers} markers", path)
        values = _numbers(cells[:3 * n_markers], path, f"frame row {i + 1}")  # short rows: trailing misses
        data[i, :len(values)] = values
    xyz = data.reshape(len(rows), n_markers, 3) * scale
    return _motion(xyz, names, fps, Path(path).stem, path), stated


def _check_complete(rows: list[str], stated: str | None, text: str, path) -> None:
    """Refuse a TRC cut short: fewer rows than its ``NumFrames``, or a last row cut mid-way (shorter than the one
    before it, with no line end after it). Short rows elsewhere are trailing missing markers, as writers do."""
    if stated is not None and stated.isdigit() and len(rows) < int(stated):
        raise InputError(f"TRC header says {int(stated)} frames but the file has {len(rows)} (cut short?)", path)
    if len(rows) >= 2 and not text.endswith(("\n", "\r")) and len(rows[-1].split("\t")) < len(rows[-2].split("\t")):
        raise InputError(f"the last frame row ({len(rows)}) is cut mid-row (a truncated file?)", path)


def csv_text(motion: Motion3D) -> str:
    """CSV text: ``frame,time_s,<joint>_x_m,<joint>_y_m,<joint>_z_m,...``, metres, world axes."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["frame", "time_s"] + [f"{n}_{a}_m" for n in motion.joint_names for a in "xyz"])
    for k in range(motion.n_frames):
        writer.writerow([k, repr(k / motion.fps)] + [_fmt(v) for v in motion.xyz[k].ravel()])
    return out.getvalue()


def read_csv(path: str | os.PathLike) -> Motion3D:
    """Read a CSV written by :func:`csv_text` (columns ``frame, time_s, <joint>_x_m, ...``; metres)."""
    rows = list(csv.reader(Path(path).read_text(encoding="utf-8", errors="replace").splitlines()))
    if not rows or rows[0][:2] != ["frame", "time_s"]:
        raise InputError("not a mitori motion CSV (the header must start with frame,time_s)", path)
    cols = rows[0][2:]
    if len(cols) == 0 or len(cols) % 3 or not all(c.endswith(f"_{a}_m") for c, a in zip(cols, "xyz" * len(cols))):
        raise InputError("CSV columns must be <joint>_x_m, <joint>_y_m, <joint>_z_m for each joint", path)
    names = [c[:-4] for c in cols[::3]]
    data = rows[1:]
    bad = [i for i, r in enumerate(data) if len(r) != len(rows[0])]
    if bad:
        raise InputError(f"row {bad[0] + 2} has {len(data[bad[0]])} cells, expected {len(rows[0])}", path)
    xyz = np.array([_numbers(r[2:], path, f"row {i + 2}") for i, r in enumerate(data)]).reshape(len(data), -1, 3)
    times = np.array([_numbers(r[1:2], path, f"row {i + 2}")[0] for i, r in enumerate(data)])
    if len(times) < 2 or not np.all(np.diff(times) > 0):
        raise InputError("need at least 2 rows with increasing time_s to know the frame rate", path)
    fps = float(np.round(1.0 / np.median(np.diff(times)), 6))
    return _motion(xyz, names, fps, Path(path).stem, path)


def _motion(xyz, names, fps, name, path) -> Motion3D:
    try:
        return Motion3D(xyz, tuple(names), fps, name)
    except ValueError as exc:
        raise InputError(str(exc), path) from None

"""Plain per-camera keypoint files: a wide CSV, or an NPZ of arrays.

CSV: a header ``frame, <joint>_x, <joint>_y[, <joint>_score], ...`` then one row per frame; an empty cell or
``nan`` is a missing value; without ``_score`` columns every observed keypoint scores 1. Joint names are mapped
to canonical names. NPZ: ``xy (F, J, 2)`` or ``(F, P, J, 2)`` pixels, optional ``score`` of the matching shape,
``joint_names (J,)`` and optional ``frames (F,)``.
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path

import numpy as np

from base.errors import InputError
from base.joints import canonical_name
from base.npz import names_of, read_npz
from capture.keypoints.person_detections import Detections, check_frames


def read_plain_csv(path: str | os.PathLike, joints=None) -> Detections:
    """Read one camera's wide CSV (see the module docstring).

    Raises:
        FileNotFoundError: no such file.
        InputError: no ``frame`` column, a joint without both ``_x`` and ``_y``, ragged or non-numeric rows.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: keypoint file not found")
    try:
        rows = [r for r in csv.reader(io.StringIO(path.read_text(encoding="utf-8"))) if r]
    except (UnicodeDecodeError, csv.Error) as exc:
        raise InputError(f"not a readable CSV file ({exc})", path) from None
    if not rows or rows[0][0].strip().lower() != "frame":
        raise InputError("expected a header row starting with 'frame'", path)
    header = [h.strip() for h in rows[0]]
    fields = {}
    for k, name in enumerate(header[1:], start=1):
        base, _, coord = name.rpartition("_")
        if coord.lower() not in ("x", "y", "score") or not base:
            raise InputError(f"column {name!r}: expected <joint>_x, <joint>_y or <joint>_score", path)
        fields.setdefault(canonical_name(base), {})[coord.lower()] = k
    incomplete = [j for j, f in fields.items() if not {"x", "y"} <= set(f)]
    if incomplete:
        raise InputError(f"joints {incomplete} lack an _x or _y column", path)
    values = _numbers(rows[1:], len(header), path)
    names = tuple(joints) if joints is not None else tuple(fields)
    unknown = [j for j in names if j not in fields]
    if unknown:
        raise InputError(f"no joints {unknown}; the file has {list(fields)}", path)
    xy = np.stack([values[:, [fields[j]["x"], fields[j]["y"]]] for j in names], axis=1)[:, None]
    score = np.stack([values[:, fields[j]["score"]] if "score" in fields[j] else np.ones(len(values))
                      for j in names], axis=1)[:, None]
    return _detections(xy, score, values[:, 0], names, path)


def _numbers(rows, width: int, path) -> np.ndarray:
    out = np.full((len(rows), width), np.nan)
    for r, row in enumerate(rows):
        if len(row) != width:
            raise InputError(f"row {r + 1}: {len(row)} cells, the header has {width} (truncated file?)", path)
        try:
            out[r] = [float(v) if v.strip() else np.nan for v in row]
        except ValueError:
            raise InputError(f"row {r + 1} (frame {row[0]!r}): a value is not a number", path) from None
    if np.isnan(out[:, 0]).any() or np.any(out[:, 0] != np.round(out[:, 0])):
        raise InputError("every row needs an integer frame number", path)
    check_frames(out[:, 0], path)                 # before the numbers become array rows
    return out


def read_plain_npz(path: str | os.PathLike, joints=None) -> Detections:
    """Read one camera's NPZ (see the module docstring).

    Raises:
        FileNotFoundError, InputError: unreadable file, missing ``xy``/``joint_names``, wrong shapes.
    """
    data = read_npz(path, ("xy", "joint_names"))
    names = tuple(canonical_name(n) for n in names_of(data, "joint_names", path))
    xy = np.asarray(data["xy"], dtype=float)
    if xy.ndim == 3:
        xy = xy[:, None]
    if xy.ndim != 4 or xy.shape[2:] != (len(names), 2):
        raise InputError(f"'xy' must have shape (F, {len(names)}, 2) or (F, P, {len(names)}, 2), got "
                         f"{data['xy'].shape}", path)
    score = np.asarray(data.get("score", np.ones(xy.shape[:3])), dtype=float).reshape(-1)
    if score.size != np.prod(xy.shape[:3]):
        raise InputError(f"'score' must match 'xy' without its last axis, got {data['score'].shape}", path)
    frames = data.get("frames", np.arange(xy.shape[0]))
    if frames.shape != (xy.shape[0],) or frames.dtype.kind not in "iu":
        raise InputError(f"'frames' must be {xy.shape[0]} integers, got {frames.dtype} {frames.shape}", path)
    frames = check_frames(frames, path)
    unknown = [j for j in joints or () if j not in names]
    if unknown:
        raise InputError(f"no joints {unknown}; the file has {list(names)}", path)
    keep = [names.index(j) for j in joints] if joints is not None else list(range(len(names)))
    return _detections(xy[:, :, keep], score.reshape(xy.shape[:3])[:, :, keep], frames,
                       tuple(names[k] for k in keep), path)


def _detections(xy, score, frames, names, path) -> Detections:
    missing = ~np.isfinite(xy).all(-1) | ~(score > 0)
    xy = np.where(missing[..., None], np.nan, xy)
    score = np.clip(np.where(missing, 0.0, score), 0.0, 1.0)
    return Detections(xy, score, np.asarray(frames, dtype=int), tuple(names), str(path))

"""DeepLabCut output: the multi-row-header CSV, and the pandas HDF5 file, both read without pandas.

CSV: header rows ``scorer``, optionally ``individuals`` (multi-animal projects), ``bodyparts`` and ``coords``
(``x``, ``y``, ``likelihood``), then one row per frame whose first cell is the frame number or image path.
HDF5: pandas' two layouts are read with h5py. *fixed* (``format="fixed"``): the columns are a MultiIndex
stored as ``axis0_level{i}`` / ``axis0_label{i}`` arrays, the values ``block{k}_values (rows, columns)``.
*table* (DeepLabCut's default, ``format="table"``): the values are the ``values_block_0`` field of
``<key>/table``, the column names a pickled list in the table's ``non_index_axes`` attribute, which is read
with an unpickler that only builds lists, tuples, strings and numbers (no classes, so no code runs).
Body-part names are mapped to canonical names (``LShoulder`` -> ``left_shoulder``); each individual is a person.
"""

from __future__ import annotations

import csv
import io
import os
import pickle
from pathlib import Path

import numpy as np

from base.errors import InputError
from base.joints import CANONICAL_ORDER, canonical_name
from capture.keypoints.person_detections import Detections, check_frames, frame_number


def read_deeplabcut(path: str | os.PathLike, joints=None) -> Detections:
    """Read one camera's DeepLabCut ``.csv`` or ``.h5`` file.

    Args:
        path: the file.
        joints: canonical joint names to keep (default: every body part, canonical ones first).

    Raises:
        FileNotFoundError: no such file.
        InputError: malformed header, ragged or non-numeric rows, an HDF5 file pandas did not write (names the
            file and the row).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: keypoint file not found")
    try:
        if path.suffix.lower() in (".h5", ".hdf5", ".hdf"):
            columns, index, values = _read_h5(path)
        else:
            columns, index, values = _read_csv(path)
        return _to_detections(columns, index, values, joints, path)
    except (KeyError, IndexError, TypeError, ValueError, OverflowError, RuntimeError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(f"not a DeepLabCut table this reader understands ({type(exc).__name__}: {exc}); export "
                         "it again from DeepLabCut as CSV", path) from None


def _read_csv(path: Path):
    try:
        rows = list(csv.reader(io.StringIO(path.read_text(encoding="utf-8"))))
    except (UnicodeDecodeError, csv.Error) as exc:
        raise InputError(f"not a readable CSV file ({exc})", path) from None
    levels = []
    while rows and rows[0] and rows[0][0].strip().lower() in ("scorer", "individuals", "bodyparts", "coords"):
        levels.append(rows.pop(0))
    names = [lv[0].strip().lower() for lv in levels]
    if "bodyparts" not in names or "coords" not in names:
        raise InputError("expected DeepLabCut header rows 'scorer', 'bodyparts' and 'coords'", path)
    width = len(levels[0])
    if any(len(lv) != width for lv in levels):
        raise InputError("header rows have different numbers of columns", path)
    columns = [tuple(lv[k].strip() for lv in levels) for k in range(1, width)]
    columns = [dict(zip(names, col)) for col in columns]
    index, values = [], np.full((len(rows), width - 1), np.nan)
    for r, row in enumerate(rows):
        if not row:
            continue
        if len(row) != width:
            raise InputError(f"data row {r + 1}: {len(row)} cells, the header has {width} (truncated file?)", path)
        index.append(row[0])
        try:
            values[r] = [float(v) if v.strip() else np.nan for v in row[1:]]
        except ValueError:
            raise InputError(f"data row {r + 1} (frame {row[0]!r}): a value is not a number", path) from None
    return columns, index, values[[bool(row) for row in rows]]


class _PlainUnpickler(pickle.Unpickler):
    """Builds only built-in containers, strings and numbers: any class reference is refused."""

    def find_class(self, module, name):
        raise pickle.UnpicklingError(f"refusing to load {module}.{name}")


def _read_h5(path: Path):
    import h5py  # heavy: imported only by the reader that needs it

    try:
        with h5py.File(path, "r") as h5:
            groups = [k for k in h5.keys() if isinstance(h5[k], h5py.Group)]
            if not groups:
                raise InputError("no pandas DataFrame group in this HDF5 file", path)
            group = h5[groups[0]]
            if "table" in group:
                return _read_table(group, path)
            return _read_fixed(group, path)
    except OSError as exc:
        raise InputError(f"not a readable HDF5 file, truncated? ({exc})", path) from None


def _text(values) -> list[str]:
    return [v.decode("utf-8") if isinstance(v, bytes) else str(v) for v in values]


def _read_fixed(group, path: Path):
    levels = int(group.attrs.get("axis0_nlevels", 0))
    if levels < 3 or "block0_values" not in group:
        raise InputError("expected a pandas 'fixed' DataFrame with DeepLabCut's column levels", path)
    names = [("scorer", "bodyparts", "coords"), ("scorer", "individuals", "bodyparts", "coords")][levels == 4]
    cols = list(zip(*[[_text(group[f"axis0_level{i}"][()])[c] for c in group[f"axis0_label{i}"][()]]
                      for i in range(levels)]))
    items = list(zip(*[[_text(group[f"block0_items_level{i}"][()])[c] for c in group[f"block0_items_label{i}"][()]]
                       for i in range(levels)]))
    values = np.asarray(group["block0_values"][()], dtype=float)
    if values.ndim != 2 or values.shape[1] != len(items):
        raise InputError(f"block0_values has shape {values.shape}, expected (frames, {len(items)})", path)
    order = [items.index(c) for c in cols if c in items]
    index = list(group["axis1"][()]) if "axis1" in group else list(range(len(values)))
    return [dict(zip(names, cols[k])) for k in range(len(order))], index, values[:, order]


def _read_table(group, path: Path):
    table = group["table"]
    if "values_block_0" not in (table.dtype.names or ()):
        raise InputError("pandas table without a 'values_block_0' column", path)
    raw = table.attrs.get("non_index_axes")
    try:
        axes = _PlainUnpickler(io.BytesIO(bytes(raw))).load() if raw is not None else None
        labels = dict(axes)[1]
    except (pickle.UnpicklingError, TypeError, ValueError, KeyError, EOFError):
        raise InputError("cannot read the column names of this pandas table; export the file as CSV", path) from None
    width = len(labels[0]) if labels else 0
    names = [("scorer", "bodyparts", "coords"), ("scorer", "individuals", "bodyparts", "coords")][width == 4]
    values = np.asarray(table["values_block_0"], dtype=float)
    index = list(table["index"]) if "index" in table.dtype.names else list(range(len(values)))
    if values.ndim != 2 or values.shape[1] != len(labels):
        raise InputError(f"values have shape {values.shape}, expected (frames, {len(labels)})", path)
    return [dict(zip(names, map(str, lab))) for lab in labels], index, values


def _to_detections(columns, index, values, joints, path) -> Detections:
    people = list(dict.fromkeys(c.get("individuals", "single") for c in columns))
    parts = list(dict.fromkeys(canonical_name(c["bodyparts"]) for c in columns))
    names = tuple(joints) if joints is not None else tuple(
        [j for j in CANONICAL_ORDER if j in parts] + [j for j in parts if j not in CANONICAL_ORDER])
    unknown = [j for j in names if j not in parts]
    if unknown:
        raise InputError(f"no body parts {unknown}; the file has {parts}", path)
    xy = np.full((len(values), len(people), len(names), 2), np.nan)
    score = np.zeros(xy.shape[:3])
    for k, col in enumerate(columns):
        joint = canonical_name(col["bodyparts"])
        if joint not in names:
            continue
        p, j = people.index(col.get("individuals", "single")), names.index(joint)
        coord = col["coords"].lower()
        if coord in ("x", "y"):
            xy[:, p, j, "xy".index(coord)] = values[:, k]
        elif coord == "likelihood":
            score[:, p, j] = np.nan_to_num(values[:, k])
    has_score = any(c["coords"].lower() == "likelihood" for c in columns)
    missing = ~np.isfinite(xy).all(-1) | (has_score & ~(score > 0))
    score = np.where(missing, 0.0, score if has_score else 1.0)
    xy[missing] = np.nan
    if len(index) != len(values):
        raise InputError(f"{len(index)} frame numbers for {len(values)} rows", path)
    frames = check_frames([_index_number(v, r, path) for r, v in enumerate(index)] or np.zeros(0, np.int64), path)
    return Detections(xy, np.clip(score, 0.0, 1.0), frames, names, str(path))


def _index_number(value, row: int, path) -> int:
    if isinstance(value, (bytes, str)):
        text = value.decode("utf-8") if isinstance(value, bytes) else value
        return frame_number(text, path) if any(ch.isdigit() for ch in text) else row
    if not np.isfinite(value) or value != int(value):
        raise InputError(f"row {row}: frame number {value!r} is not a whole number", path)
    return int(value)

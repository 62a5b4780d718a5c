"""Board detections of one camera as an NPZ file: the hand-off between board detection and rig calibration."""

from __future__ import annotations

import os

import numpy as np

from base.errors import InputError
from base.files import atomic_path
from base.npz import read_npz
from capture.calibration.boards import BoardDetection


def save_detections(detections: list[BoardDetection], labels: list[str], path: str | os.PathLike) -> None:
    """Write V views' detections (``ids``/``xy`` concatenated, ``counts (V,)``, ``image_wh (V, 2)``, ``reasons``,
    ``labels``), atomically."""
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, ids=np.concatenate([d.ids for d in detections]).astype(np.int64),
                 xy=np.concatenate([d.xy for d in detections]).reshape(-1, 2),
                 counts=np.array([len(d) for d in detections], np.int64),
                 image_wh=np.array([d.image_wh for d in detections], np.int64).reshape(-1, 2),
                 reasons=np.array([d.reason for d in detections], dtype=str), labels=np.array(labels, dtype=str))


def load_detections(path: str | os.PathLike) -> list[BoardDetection]:
    """Read a file written by :func:`save_detections`.

    Raises:
        FileNotFoundError, InputError: unreadable, missing arrays, or inconsistent counts (names the file).
    """
    data = read_npz(path, ("ids", "xy", "counts", "image_wh", "reasons"))
    counts = data["counts"]
    n_ids = len(data["ids"])
    if (counts.ndim != 1 or np.any(counts < 0) or counts.sum() != n_ids or len(data["xy"]) != n_ids
            or data["image_wh"].shape != (len(counts), 2) or data["reasons"].shape != counts.shape):
        raise InputError("board detections are inconsistent (counts, ids, xy, image_wh, reasons)", path)
    bounds = np.concatenate([[0], np.cumsum(counts)])
    return [BoardDetection(data["ids"][a:b], data["xy"][a:b], tuple(wh), str(reason))
            for a, b, wh, reason in zip(bounds[:-1], bounds[1:], data["image_wh"], data["reasons"])]

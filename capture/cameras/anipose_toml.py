"""Anipose / Pose2Sim calibration TOML, the exchange format of the field.

One table per camera, in file order (``cam_10`` stays after ``cam_9``)::

    [cam_0]
    name = "cam_0"
    size = [1920.0, 1080.0]                 # width, height, pixels
    matrix = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]
    distortions = [k1, k2, p1, p2, k3]      # or 4 values: (k1, k2, p1, p2) pinhole, (k1..k4) fisheye
    rotation = [rx, ry, rz]                 # Rodrigues vector, world -> camera
    translation = [tx, ty, tz]              # metres, world -> camera
    fisheye = false

    [metadata]                              # optional, free-form

Translations are read as metres (Pose2Sim's convention). Errors are ``ConfigError`` (exit code 2) naming the
file, the table and the key.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from base.errors import ConfigError
from base.files import read_document, write_text_atomic
from base.poses import from_rotvec, to_rotvec

_REQUIRED = ("size", "matrix", "distortions", "rotation", "translation")


def _leaves_are_numbers(value) -> bool:
    if isinstance(value, list):
        return all(_leaves_are_numbers(v) for v in value)
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _numbers(path, table, key, value, shape) -> np.ndarray:
    """``value`` as a float array of ``shape``, or a ConfigError naming the key."""
    where = f"[{table}].{key}"
    if not _leaves_are_numbers(value):  # numpy would quietly turn the string "0.5" into a number
        raise ConfigError(f"{where} must be numbers of shape {shape}, got {value!r}", path)
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{where} must be numbers of shape {shape}, got {value!r}", path) from None
    if arr.shape != shape:
        raise ConfigError(f"{where} must have shape {shape}, got shape {arr.shape}", path)
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{where} contains NaN or infinite values", path)
    return arr


def _read_camera(path, table: str, entry: dict):
    """One camera table -> (name, K, dist, cam_from_world, size, fisheye)."""
    missing = [k for k in _REQUIRED if k not in entry]
    if missing:
        raise ConfigError(f"[{table}] is missing key {missing[0]!r} (required: {', '.join(_REQUIRED)})", path)
    fisheye = entry.get("fisheye", False)
    if not isinstance(fisheye, bool):
        raise ConfigError(f"[{table}].fisheye must be true or false, got {fisheye!r}", path)
    dist_raw = entry["distortions"]
    n = len(dist_raw) if isinstance(dist_raw, list) else -1
    if n not in (4, 5) or (fisheye and n != 4):
        expected = "4 values (k1..k4)" if fisheye else "4 or 5 values (k1, k2, p1, p2[, k3])"
        raise ConfigError(f"[{table}].distortions must have {expected}, got {dist_raw!r}", path)
    dist = _numbers(path, table, "distortions", dist_raw, (n,))
    if not fisheye and n == 4:
        dist = np.append(dist, 0.0)  # Pose2Sim writes (k1, k2, p1, p2): k3 = 0
    K = _numbers(path, table, "matrix", entry["matrix"], (3, 3))
    size = _numbers(path, table, "size", entry["size"], (2,))
    if np.any(size <= 0) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise ConfigError(f"[{table}]: image size and focal lengths must be positive", path)
    if np.abs(K[2] - (0.0, 0.0, 1.0)).max() > 1e-9 or K[1, 0] != 0:   # a pinhole K, invertible
        raise ConfigError(f"[{table}].matrix must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]], got rows "
                          f"{K[1].tolist()} and {K[2].tolist()} (K[2, 2] = 2 scales every ray; a singular K has no "
                          "inverse)", path)
    rvec = _numbers(path, table, "rotation", entry["rotation"], (3,))
    tvec = _numbers(path, table, "translation", entry["translation"], (3,))
    pose = from_rotvec(rvec[None], tvec[None])[0]
    name = entry.get("name", table)
    if not isinstance(name, str) or not name:
        raise ConfigError(f"[{table}].name must be a non-empty string, got {name!r}", path)
    return name, K, dist, pose, size, fisheye


def read_camera_tables(path: str | os.PathLike) -> dict:
    """Read an Anipose/Pose2Sim calibration TOML into the fields of a camera group.

    :func:`capture.cameras.group.load_calibration` (and ``CameraGroup.load``) build the
    :class:`~capture.cameras.group.CameraGroup` from them; this module does not import it, so the two never
    import each other.

    Args:
        path: the ``.toml`` file.

    Returns:
        ``{"names", "K", "dist", "cam_from_world", "image_wh", "fisheye"}``, the cameras in file order.

    Raises:
        FileNotFoundError: no such file.
        ConfigError: unparsable TOML, a missing key, a wrong shape or a non-numeric value (names table and key).
    """
    path = Path(path)
    doc = read_document(path, "calibration file", "toml", ConfigError)
    tables = {k: v for k, v in doc.items() if k != "metadata"}
    not_tables = [k for k, v in tables.items() if not isinstance(v, dict)]
    if not_tables:
        raise ConfigError(f"top-level key {not_tables[0]!r} is not a camera table", path)
    if not tables:
        raise ConfigError("no camera tables found (expected [cam_0], [cam_1], ...)", path)
    cams = [_read_camera(path, table, entry) for table, entry in tables.items()]
    fisheyes = {c[5] for c in cams}
    if len(fisheyes) > 1:
        raise ConfigError("mixing fisheye and pinhole cameras in one file is not supported", path)
    names = [c[0] for c in cams]
    if len(set(names)) != len(names):
        raise ConfigError(f"camera names must be unique, got {names}", path)
    return {"names": tuple(names), "K": np.stack([c[1] for c in cams]), "dist": np.stack([c[2] for c in cams]),
            "cam_from_world": np.stack([c[3] for c in cams]), "image_wh": np.stack([c[4] for c in cams]),
            "fisheye": fisheyes.pop()}


def calibration_document(cameras, metadata: dict | None = None) -> dict:
    """The TOML document (as a dict) that :func:`save_calibration` writes for a ``CameraGroup``."""
    doc: dict = {}
    for i, name in enumerate(cameras.names):
        rvec = to_rotvec(cameras.cam_from_world[i:i + 1])[0][0]
        doc[f"cam_{i}"] = {
            "name": name,
            "size": [float(v) for v in cameras.image_wh[i]],
            "matrix": [[float(v) for v in row] for row in cameras.K[i]],
            "distortions": [float(v) for v in cameras.dist[i]],
            "rotation": [float(v) for v in rvec],
            "translation": [float(v) for v in cameras.t[i]],
            "fisheye": cameras.fisheye,
        }
    meta = {"adjusted": False, "error": 0.0, "translation_unit": "m"}
    meta.update(metadata or {})
    doc["metadata"] = {k: v for k, v in meta.items() if not (isinstance(v, float) and math.isnan(v))}
    return doc


def save_calibration(cameras, path: str | os.PathLike, metadata: dict | None = None) -> None:
    """Write a ``CameraGroup`` as an Anipose/Pose2Sim TOML (5 pinhole or 4 fisheye coefficients), atomically."""
    import tomli_w

    write_text_atomic(path, tomli_w.dumps(calibration_document(cameras, metadata)))

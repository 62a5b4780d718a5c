"""Annotation files: the joints a user (or a clicking tool) marked in frames of a broadcast clip.

JSON, pixels in OpenCV's convention (centre of the top-left pixel at (0, 0))::

    {"image_size": [1920, 1080], "fps": 59.94, "focal_px": 2400.0,
     "frames": [{"frame": 0, "image": "optional/path.png", "clip": "optional id",
                 "points": {"left_shoulder": [x, y], "right_elbow": [x, y, confidence],
                            "left_knee": {"x": x, "y": y, "confidence": c}, ...}}]}

``fps`` and ``focal_px`` are optional. Any subset of the 12 limb joints may be given per frame. Frames that share
a clip id are matched jointly by default (``[match] smoothing = "auto"``); frames without one, or of different
clips, never influence each other. Every field: ``docs/annotations.md``.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from base.errors import InputError
from base.files import read_document, write_text_atomic
from match.result import Clicks

_TOP_KEYS = {"image_size", "fps", "focal_px", "frames"}
_FRAME_KEYS = {"frame", "image", "clip", "points"}


@dataclass(frozen=True)
class AnnotatedFrame:
    """One annotated broadcast frame: its clicks, clip id and optional image path."""

    clicks: Clicks
    clip: str = ""
    image: str | None = None


@dataclass(frozen=True)
class Annotations:
    """A whole annotation file: ``image_wh (2,)`` pixels, the clip's ``fps`` (None when the file gives none), the
    annotated frames, and the camera's ``focal_px`` when known (pixels, else None)."""

    image_wh: tuple[float, float]
    fps: float | None
    frames: tuple[AnnotatedFrame, ...]
    focal_px: float | None = None


def _point(name, value, where):
    """``[x, y]``, ``[x, y, c]`` or ``{"x", "y", "confidence"}`` -> (x, y, c)."""
    if isinstance(value, dict):
        extra = set(value) - {"x", "y", "confidence"}
        if extra or not {"x", "y"} <= set(value):
            raise InputError(f"{where}: point {name!r} must have keys x, y[, confidence], got {sorted(value)}")
        value = [value["x"], value["y"], value.get("confidence", 1.0)]
    if not isinstance(value, list) or len(value) not in (2, 3) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        raise InputError(f"{where}: point {name!r} must be [x, y] or [x, y, confidence] numbers, got {value!r}")
    x, y, *c = value
    return float(x), float(y), float(c[0]) if c else 1.0


def _frame(entry, i, image_wh, focal_px=None) -> AnnotatedFrame:
    where = f"frames[{i}]"
    if not isinstance(entry, dict):
        raise InputError(f"{where} must be an object with 'frame' and 'points', got {type(entry).__name__}")
    unknown = sorted(set(entry) - _FRAME_KEYS)
    if unknown:
        raise InputError(f"{where}: unknown key {unknown[0]!r} (keys: {', '.join(sorted(_FRAME_KEYS))})")
    frame = entry.get("frame")
    if not isinstance(frame, int) or isinstance(frame, bool) or frame < 0:
        raise InputError(f"{where}: 'frame' must be a frame number >= 0, got {frame!r}")
    points = entry.get("points")
    if not isinstance(points, dict) or not points:
        raise InputError(f"{where} (frame {frame}): 'points' must be a non-empty object of joint: [x, y]")
    parsed = {n: _point(n, v, f"{where} (frame {frame})") for n, v in points.items()}
    clip, image = entry.get("clip", ""), entry.get("image")
    if not isinstance(clip, (str, int)) or isinstance(clip, bool):
        raise InputError(f"{where}: 'clip' must be a string id, got {clip!r}")
    if image is not None and not isinstance(image, str):
        raise InputError(f"{where}: 'image' must be a path string, got {image!r}")
    try:
        clicks = Clicks(tuple(parsed), [p[:2] for p in parsed.values()], image_wh,
                        [p[2] for p in parsed.values()], frame, focal_px)
    except InputError as exc:
        raise InputError(f"{where} (frame {frame}): {exc.detail.removeprefix('clicks: ')}") from None
    return AnnotatedFrame(clicks, str(clip), image)


def parse_annotations(doc) -> Annotations:
    """Validate a parsed annotation document; ``InputError`` naming the first problem."""
    if not isinstance(doc, dict):
        raise InputError(f"expected a JSON object with image_size, fps and frames, got {type(doc).__name__}")
    unknown = sorted(set(doc) - _TOP_KEYS)
    if unknown:
        raise InputError(f"unknown key {unknown[0]!r} (keys: {', '.join(sorted(_TOP_KEYS))})")
    size = doc.get("image_size")
    if not (isinstance(size, list) and len(size) == 2 and all(isinstance(v, (int, float)) and v > 0 for v in size)):
        raise InputError(f"'image_size' must be [width, height] in pixels, got {size!r}")
    fps, focal = doc.get("fps"), doc.get("focal_px")
    for key, value in (("fps", fps), ("focal_px", focal)):
        if value is not None and not _positive(value):
            raise InputError(f"{key!r} must be a positive number (or left out), got {value!r}")
    frames = doc.get("frames")
    if not isinstance(frames, list) or not frames:
        raise InputError("'frames' must be a non-empty list of annotated frames")
    parsed = tuple(_frame(entry, i, size, focal) for i, entry in enumerate(frames))
    seen = set()
    for f in parsed:
        key = (f.clip, f.clicks.frame)
        if key in seen:
            raise InputError(f"frame {f.clicks.frame} of clip {f.clip!r} is annotated twice")
        seen.add(key)
    return Annotations((float(size[0]), float(size[1])), None if fps is None else float(fps), parsed,
                       None if focal is None else float(focal))


def _positive(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and bool(np.isfinite(value)) and value > 0


def load_annotations(path: str | os.PathLike) -> Annotations:
    """Read and validate an annotation JSON file.

    Raises:
        FileNotFoundError: no such file.
        InputError: invalid JSON or content; the message names the file, the frame and the problem.
    """
    path = Path(path)
    doc = read_document(path, "annotation file", "json", InputError)
    try:
        return parse_annotations(doc)
    except InputError as exc:
        raise InputError(exc.detail, path) from None


def save_annotations(annotations: Annotations, path: str | os.PathLike) -> None:
    """Write ``annotations`` in the format :func:`load_annotations` reads, atomically."""
    frames = []
    for f in annotations.frames:
        c = f.clicks
        points = {n: [float(x), float(y)] + ([float(w)] if w != 1.0 else [])
                  for n, (x, y), w in zip(c.joint_names, c.xy, c.confidence)}
        entry = {"frame": c.frame, "points": points}
        entry.update({k: v for k, v in (("clip", f.clip), ("image", f.image)) if v})
        frames.append(entry)
    doc = {"image_size": list(annotations.image_wh)}
    doc.update({k: v for k, v in (("fps", annotations.fps), ("focal_px", annotations.focal_px)) if v is not None})
    doc["frames"] = frames
    write_text_atomic(path, json.dumps(doc, indent=2) + "\n")

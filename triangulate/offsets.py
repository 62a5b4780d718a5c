"""Per-camera time offsets (``offsets.json``) and putting every camera on the reference camera's timeline.

Convention: camera ``c``'s frame ``k``, taken at its own time ``t = k / fps_c`` (or its timestamp), shows the
moment ``t + offset_s`` of the reference camera's clock. A camera that started recording 7 frames after the
reference (its frame 0 is the reference's frame 7) has ``offset_frames = +7``. ``offset_frames`` is in the
camera's own frames, ``offset_s * fps_c``.

``offsets.json``::

    {"format": "mitori-offsets", "version": 1, "reference": "cam01",
     "cameras": [{"name": "cam01", "fps": 60.0, "offset_s": 0.0, "offset_frames": 0.0, "confidence": 1.0,
                  "uncertainty_frames": 0.0, "ambiguous": false, "warning": null, ...}, ...]}

Only ``name`` and ``offset_s`` (or ``offset_frames`` with ``fps``) are required in a hand-written file.
"""

from __future__ import annotations

import json
import logging
import math
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from base.errors import InputError
from base.files import read_document, write_text_atomic
from capture.keypoints.tracks2d import Tracks2D
from triangulate.resample import frame_times, resample_linear

FORMAT = "mitori-offsets"
log = logging.getLogger(__name__)


@dataclass(frozen=True)
class CameraOffset:
    """One camera's offset and how sure it is.

    Attributes:
        name: the camera.
        fps: its frame rate, frames per second.
        offset_s: add to the camera's own times to get reference times, seconds.
        confidence: the probability that ``offset_s`` is within half a frame of the truth, under a Gaussian
            error of standard deviation ``uncertainty_frames``, in [0, 1] (1 for the reference).
        uncertainty_frames: standard deviation of the offset (block jackknife over time), camera frames.
        coarse_offset_frames: the whole-frame offset from correlating 2D joint speeds.
        speed_correlation: that correlation's peak value (Pearson, -1..1).
        motion_px: the median 2D joint speed of the camera's track, pixels per frame.
        ambiguous: True when the offset should not be trusted; ``warning`` says why.
        warning: None, or the reason.
    """

    name: str
    fps: float
    offset_s: float
    confidence: float = 1.0
    uncertainty_frames: float = 0.0
    coarse_offset_frames: float = 0.0
    speed_correlation: float = 1.0
    motion_px: float = float("nan")
    ambiguous: bool = False
    warning: str | None = None

    @property
    def offset_frames(self) -> float:
        """The offset in the camera's own frames."""
        return self.offset_s * self.fps


@dataclass(frozen=True)
class SyncResult:
    """Every camera's offset relative to ``reference``, in the tracks' camera order."""

    reference: str
    cameras: tuple[CameraOffset, ...]
    details: dict = field(default_factory=dict)

    def __getitem__(self, name: str) -> CameraOffset:
        for cam in self.cameras:
            if cam.name == name:
                return cam
        raise KeyError(name)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.cameras)

    @property
    def ambiguous(self) -> tuple[str, ...]:
        """The cameras whose offsets are ambiguous."""
        return tuple(c.name for c in self.cameras if c.ambiguous)


def _clean(value):
    if isinstance(value, float):
        return None if not math.isfinite(value) else round(value, 6)
    return value


def offsets_document(result: SyncResult) -> dict:
    """The JSON document :func:`save_offsets` writes."""
    cams = []
    for cam in result.cameras:
        row = {k: _clean(v) for k, v in asdict(cam).items()}
        row["offset_frames"] = _clean(cam.offset_frames)
        cams.append(row)
    return {"format": FORMAT, "version": 1, "reference": result.reference,
            "convention": "camera frame k, at its own time t = k / fps, is reference time t + offset_s",
            "cameras": cams, "details": {k: _clean(v) for k, v in result.details.items()}}


def save_offsets(result: SyncResult, path: str | os.PathLike) -> None:
    """Write ``result`` as ``offsets.json``, atomically."""
    write_text_atomic(path, json.dumps(offsets_document(result), indent=2) + "\n")


def _number(path, where: str, row: dict, key: str, positive: bool = False) -> float:
    value = row.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or (
            positive and value <= 0):
        kind = "a positive number" if positive else "a finite number"
        raise InputError(f"{where}.{key}: expected {kind}, got {value!r}", path)
    return float(value)


def load_offsets(path: str | os.PathLike) -> SyncResult:
    """Read an ``offsets.json`` (written by ``mitori sync``, or by hand with ``name`` and ``offset_s``).

    Raises:
        FileNotFoundError: no such file.
        InputError: not JSON, not an offsets document, a camera without a usable offset (names the file).
    """
    path = Path(path)
    doc = read_document(path, "offsets file", "json")
    if not isinstance(doc, dict) or not isinstance(doc.get("cameras"), list) or not doc["cameras"]:
        raise InputError("expected an offsets document with a non-empty 'cameras' list (see mitori sync)", path)
    cams = []
    for i, row in enumerate(doc["cameras"]):
        if not isinstance(row, dict) or not isinstance(row.get("name"), str):
            raise InputError(f"cameras[{i}]: expected an object with a 'name'", path)
        where = f"cameras[{i}] ({row['name']})"
        fps = _number(path, where, row, "fps", positive=True) if "fps" in row else float("nan")
        if "offset_s" in row:
            offset = _number(path, where, row, "offset_s")
        elif "offset_frames" in row and math.isfinite(fps):
            offset = _number(path, where, row, "offset_frames") / fps
        else:
            raise InputError(f"{where}: needs 'offset_s' (or 'offset_frames' and 'fps')", path)
        cams.append(CameraOffset(row["name"], fps, offset, ambiguous=bool(row.get("ambiguous", False)),
                                 warning=row.get("warning")))
    names = [c.name for c in cams]
    if len(set(names)) != len(names):
        raise InputError(f"camera names repeat: {names}", path)
    reference = doc.get("reference", names[0])
    if reference not in names:
        raise InputError(f"reference {reference!r} is not among the cameras {names}", path)
    return SyncResult(reference, tuple(cams))


def apply_offsets(tracks: Tracks2D, offsets: SyncResult, *, times: dict | None = None,
                  source: str | os.PathLike | None = None) -> Tracks2D:
    """Resample every camera of ``tracks`` onto the reference camera's frames (linear interpolation).

    Camera ``c`` is read at its own times ``t_ref - offset_c``; frames it does not cover, or whose two
    neighbouring frames are not both observed, are missing. An integer offset shifts the track exactly.

    Args:
        tracks: ``(C, F, J, 2)``; camera ``c``'s frame ``k`` was taken at ``k / fps_c``, with ``fps_c`` from
            ``offsets`` (the frame rate the offsets were measured with; ``tracks.fps`` where it has none).
        offsets: the offsets of (at least) every camera of ``tracks``, and the reference among them.
        times: ``{camera: (F,) seconds}`` capture times that replace ``k / fps_c``.
        source: the offsets file, for messages.

    Returns:
        Tracks on the reference camera's timeline, at its frame rate (same cameras, joints and frame count).

    Raises:
        InputError: a camera without an offset, or a reference the tracks lack.
    """
    missing = [c for c in tracks.camera_names if c not in offsets.names]
    if missing or offsets.reference not in tracks.camera_names:
        what = f"no offset for cameras {missing}" if missing else \
            f"the reference camera {offsets.reference!r} is not among the tracks' cameras"
        raise InputError(f"{what} (tracks: {list(tracks.camera_names)})", source)
    times = times or {}
    doubtful = [c for c in offsets.ambiguous if c in tracks.camera_names]
    if doubtful:
        log.warning("%sapplying offsets that mitori sync flagged as ambiguous, for cameras %s",
                    f"{source}: " if source else "", doubtful)

    def fps_of(name):
        fps = offsets[name].fps
        return fps if math.isfinite(fps) else tracks.fps

    def times_of(name):
        return frame_times(tracks.n_frames, fps_of(name), times.get(name))

    clock = times_of(offsets.reference) + offsets[offsets.reference].offset_s    # the reference frames' moments
    xy, score = np.empty_like(tracks.xy), np.empty_like(tracks.score)
    for c, name in enumerate(tracks.camera_names):
        xy[c], score[c] = resample_linear(tracks.xy[c], tracks.score[c], times_of(name),
                                          clock - offsets[name].offset_s)
    return Tracks2D(xy, score, tracks.joint_names, tracks.camera_names, fps_of(offsets.reference))

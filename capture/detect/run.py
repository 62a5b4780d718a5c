"""Detection as a step: one video or image folder -> a keypoint NPZ (and a contact sheet).

The NPZ is the plain keypoint format :func:`capture.keypoints.read_plain_npz` reads (``mitori triangulate
--keypoints NAME=FILE``): ``xy`` ``(F, J, 2)`` pixels of the original frames, or ``(F, P, J, 2)`` when several
people are kept; ``score`` of the matching shape; ``joint_names`` (canonical); ``frames`` (source frame
numbers). Beside them, ignored by that reader: ``fps``, ``timestamps_s (F,)``, ``image_wh (2,)``,
``person_score (F[, P])``, ``sides_swapped (F[, P])`` (frames whose left/right were exchanged back),
``detector`` and ``source`` (the input's file name).
"""

from __future__ import annotations

import importlib
import logging
import os
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from base.arrays import evenly_spaced
from base.errors import ConfigError
from base.files import atomic_path
from capture.detect.backend import PoseBackend
from capture.detect.config import DetectConfig
from capture.detect.contact_sheet import Thumbnails, write_contact_sheet
from capture.detect.sides import fix_sides
from capture.detect.tracking import PeopleTracks, track_people
from capture.footage import Footage, open_footage

log = logging.getLogger(__name__)

MIN_SCORE = 0.3      # joint confidence counted as found in the summary's mean confidence
LOW_RATE = 0.9       # a person found in fewer than this share of frames is warned about


def make_backend(conf: DetectConfig) -> PoseBackend:
    """The backend ``conf.backend`` names: ``blazepose``, or ``module:factory`` (a callable taking the
    :class:`DetectConfig` and returning a :class:`~capture.detect.backend.PoseBackend`).

    Raises:
        ConfigError: an unknown name, a factory that cannot be imported, or a result that is not a backend.
    """
    if conf.backend == "blazepose":
        from capture.detect.blazepose import BlazePose

        return BlazePose(conf)
    module, sep, attr = conf.backend.partition(":")
    if not sep:
        raise ConfigError(f"detect.backend = {conf.backend!r}: expected 'blazepose' or 'module:factory'")
    try:
        factory = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"detect.backend = {conf.backend!r} cannot be loaded ({exc})") from None
    backend = factory(conf)
    if not isinstance(backend, PoseBackend):
        raise ConfigError(f"detect.backend = {conf.backend!r} returned {type(backend).__name__}, which lacks "
                          "name, joint_names or detect()")
    return backend


def detect_footage(path: str | os.PathLike, out_npz: str | os.PathLike, conf: DetectConfig | None = None, *,
                   backend: PoseBackend | None = None, contact_sheet: str | os.PathLike | None = None,
                   progress: Callable[[int], None] | None = None) -> dict:
    """Detect people in one video or image folder and write their 2D joints (see the module docstring).

    Args:
        path: a video file or a folder of images (:func:`capture.footage.open_footage`).
        out_npz: the keypoint file to write (atomically: an interrupted run leaves nothing half-written).
        conf: the ``[detect]`` settings (default: the defaults).
        backend: a ready backend (default: :func:`make_backend` of ``conf``).
        contact_sheet: the PNG to write (default: ``out_npz`` with suffix ``.png`` when ``conf.contact_sheet``).
        progress: called with the number of frames done since the last call.

    Returns:
        A summary: ``source``, ``frames``, ``detected`` (frames with a person), ``detection_rate``,
        ``mean_score`` (joints with score >= 0.3 in detected frames), ``sides_swapped`` (frames corrected),
        ``seconds`` and ``frames_per_s``.

    Raises:
        FileNotFoundError, InputError: unreadable footage (names the file).
        ConfigError: a backend that cannot be made.
    """
    conf = conf or DetectConfig()
    out_npz = Path(out_npz)
    started = time.perf_counter()
    backend = backend or make_backend(conf)
    with open_footage(path, conf.start, conf.stop, conf.step, conf.fps) as footage:
        thumbs = Thumbnails(footage.frame_indices, evenly_spaced(footage.frame_count, conf.sheet_frames))

        def on_frame(number: int, image: np.ndarray) -> None:
            thumbs.add(number, image)
            if progress is not None:
                progress(1)

        tracks = track_people(footage, backend, conf.people, on_frame, footage.timestamps_s)
        xy, score, swapped = _fix_sides(tracks, backend.joint_names, conf.fix_sides)
        _write(out_npz, footage, backend, xy, score, tracks.person_score, swapped)
    _warn_if_missed(footage, tracks)
    summary = _summary(footage, xy, score, swapped, time.perf_counter() - started, out_npz, None)
    if contact_sheet is not None or conf.contact_sheet:
        sheet = Path(contact_sheet) if contact_sheet is not None else out_npz.with_suffix(".png")
        title = (f"{footage.path.name}: {backend.name}, a person in {summary['detected']}/{summary['frames']} frames, "
                 f"left/right fixed in {summary['sides_swapped']}; left green, right red")
        write_contact_sheet(sheet, thumbs, footage.frame_indices, xy, score, backend.joint_names, title)
        summary["contact_sheet"] = str(sheet)
    return summary


def _warn_if_missed(footage: Footage, tracks: PeopleTracks) -> None:
    found = int((tracks.person_score[:, 0] > 0).sum()) if tracks.person_score.size else 0
    if found < footage.frame_count * LOW_RATE:
        log.warning("%s: a person was found in only %d of %d frames; check the contact sheet", footage.path, found,
                    footage.frame_count)


def _fix_sides(tracks: PeopleTracks, names, enabled: bool):
    xy, score = tracks.xy.copy(), tracks.score.copy()
    swapped = np.zeros(tracks.person_score.shape, dtype=bool)
    if enabled:
        for p in range(xy.shape[1]):
            xy[:, p], score[:, p], swapped[:, p] = fix_sides(tracks.xy[:, p], tracks.score[:, p], names)
    return xy, score, swapped


def _write(out_npz: Path, footage: Footage, backend, xy, score, person_score, swapped) -> None:
    one = xy.shape[1] == 1
    arrays = dict(
        xy=(xy[:, 0] if one else xy).astype(np.float32),
        score=(score[:, 0] if one else score).astype(np.float32),
        joint_names=np.array(backend.joint_names),
        frames=footage.frame_indices.astype(np.int64),
        fps=np.float64(footage.fps),
        timestamps_s=footage.timestamps_s.astype(np.float64),
        image_wh=np.array(footage.size_wh, dtype=np.int64),
        person_score=(person_score[:, 0] if one else person_score).astype(np.float32),
        sides_swapped=swapped[:, 0] if one else swapped,
        detector=np.array(backend.name),
        source=np.array(footage.path.name),
    )
    with atomic_path(out_npz) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, **arrays)
    log.info("wrote %s", out_npz)


def _summary(footage: Footage, xy, score, swapped, seconds: float, out_npz: Path, sheet: Path | None) -> dict:
    found = np.isfinite(xy).all(-1).any(-1)                                     # (F, P)
    detected = int(found[:, 0].sum()) if found.size else 0
    good = score[found] if found.any() else np.zeros((0, score.shape[-1]))
    n = footage.frame_count
    return dict(
        source=str(footage.path), output=str(out_npz), contact_sheet=None if sheet is None else str(sheet),
        frames=n, detected=detected, detection_rate=detected / n if n else 0.0,
        mean_score=float(good[good >= MIN_SCORE].mean()) if (good >= MIN_SCORE).any() else 0.0,
        sides_swapped=int(swapped[:, 0].sum()) if swapped.size else 0,
        fps=footage.fps, fps_source=footage.fps_source, image_wh=list(footage.size_wh),
        seconds=seconds, frames_per_s=n / seconds if seconds > 0 else float("inf"),
    )

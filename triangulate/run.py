"""The triangulate stage as a step of a run: calibration + 2D keypoints -> motion file (+ quality JSON)."""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from base.errors import InputError
from base.files import write_text_atomic
from capture.cameras.group import CameraGroup
from capture.keypoints import read_tracks
from triangulate.config import TriangulateConfig
from triangulate.motion import save_motion_npz
from triangulate.offsets import apply_offsets, load_offsets
from triangulate.people import choose_people
from triangulate.reconstruct import triangulate_tracks

log = logging.getLogger(__name__)

KeypointSources = str | os.PathLike | Sequence[str | os.PathLike] | Mapping[str, str | os.PathLike]


def _quality_arrays(quality: dict) -> dict[str, np.ndarray]:
    """The quality arrays a motion file keeps: ``reproj_error_px`` only for the cameras used (NaN for the dropped
    ones), so that its mean over the cameras is the mean the quality report gives."""
    return {"cameras_used": quality["cameras_used"],
            "reproj_error_px": np.where(quality["used"], quality["reproj_error_px"], np.nan).astype(np.float32),
            "uncertainty_mm": quality["uncertainty_mm"].astype(np.float32)}


def _sources(tracks: KeypointSources) -> str:
    if isinstance(tracks, Mapping):
        tracks = list(tracks.values())
    if isinstance(tracks, (str, os.PathLike)):
        return str(tracks)
    paths = [str(p) for p in tracks]
    return paths[0] if len(paths) == 1 else f"{paths[0]} and {len(paths) - 1} more"


def main(conf: TriangulateConfig, calibration: Path, tracks: KeypointSources, output: Path, name: str = "motion",
         *, layout: str | None = None, fps: float = 30.0, offsets: Path | None = None) -> Path:
    """Triangulate keypoints with the cameras of ``calibration``; write ``output`` and ``output`` + ``.json``.

    Args:
        conf: the ``[triangulate]`` settings.
        calibration: Anipose/Pose2Sim calibration TOML.
        tracks: one tracks ``.npz`` holding every camera, or keypoint sources per camera (a sequence in the
            calibration's camera order, or ``{camera name: path}``; see :func:`capture.keypoints.read_tracks`).
        output: the motion file; ``.npz`` holds ``xyz (F, J, 3)`` metres, ``joint_names``, ``fps``, ``name``
            and the quality arrays (``cameras_used (F, J)``, ``reproj_error_px (C, F, J)`` of the cameras used,
            NaN for the others, ``uncertainty_mm (F, J)``); ``.h5`` the same in ``/motion`` and
            ``/motion/quality``; other suffixes (``.trc``, ``.csv``, ``.c3d``) are written by
            :func:`triangulate.formats.write_motion`, without quality. The ``.json`` beside it holds the
            quality summary and the resolved config.
        name: the motion's name.
        layout: keypoint layout of OpenPose / COCO-style sources (default: by keypoint count).
        fps: frame rate of detector outputs, which do not record it (tracks ``.npz`` files do).
        offsets: an ``offsets.json`` (:mod:`triangulate.offsets`): the cameras are resampled onto the
            reference camera's timeline first, at the frame rates recorded in it.

    Raises:
        FileNotFoundError, ConfigError, InputError: unreadable or inconsistent inputs, or nothing that can be
            triangulated (names the file).
    """
    cameras = CameraGroup.load(calibration)
    timing = load_offsets(offsets) if offsets is not None else None
    tr = read_tracks(tracks, fps=fps, layout=layout, cameras=cameras, choose_people=choose_people)
    if timing is not None:
        tr = apply_offsets(tr, timing, source=offsets)
        log.info("resampled the cameras onto the timeline of %s (%s)", timing.reference, offsets)
    try:
        motion, quality = triangulate_tracks(cameras, tr, name=name, conf=conf)
    except InputError as exc:
        raise InputError(f"triangulating {name!r} ({_sources(tracks)} with {calibration}): {exc}") from None
    output = Path(output)
    report = dict(quality["summary"], camera_names=list(tr.camera_names), config=conf.model_dump(mode="json"))
    if output.suffix.lower() == ".npz":
        save_motion_npz(motion, output, **_quality_arrays(quality))
    elif output.suffix.lower() in (".h5", ".hdf5"):
        from triangulate.formats_h5 import write_motion_h5

        write_motion_h5(motion, output, **_quality_arrays(quality))
    else:
        from triangulate.formats import write_motion

        write_motion(motion, output)
    write_text_atomic(output.with_suffix(".json"), json.dumps(report, indent=2) + "\n")
    log.info("wrote %s", output)
    return output

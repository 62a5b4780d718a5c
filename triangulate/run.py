"""The triangulate stage as a step of a run: calibration + 2D tracks files -> motion file."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

from capture.camera import CameraGroup
from capture.fileio import write_text_atomic
from capture.tracks import Tracks2D, load_tracks_npz
from triangulate.config import TriangulateConfig
from triangulate.motion import save_motion_npz
from triangulate.tracks import triangulate_tracks

log = logging.getLogger(__name__)


def main(conf: TriangulateConfig, calibration: Path, tracks: Path, output: Path, name: str = "motion") -> Path:
    """Triangulate the tracks file ``tracks`` with the cameras of ``calibration``; write ``output`` (.npz).

    The output holds the motion (``xyz (F, J, 3)`` metres, ``joint_names``, ``fps``, ``name``) and the
    per-joint number of cameras used (``cameras_used (F, J)``); a ``.json`` beside it holds the quality
    summary.

    Raises:
        FileNotFoundError, ConfigError, InputError: unreadable or inconsistent inputs (names the file).
    """
    cameras = CameraGroup.load(calibration)
    tr = load_tracks_npz(tracks)
    if conf.min_score > 0:
        tr = Tracks2D(np.where((tr.score >= conf.min_score)[..., None], tr.xy, np.nan), tr.score,
                      tr.joint_names, tr.camera_names, tr.fps)
    motion, quality = triangulate_tracks(cameras, tr, name=name, min_cameras=conf.min_cameras)
    save_motion_npz(motion, output, cameras_used=quality.pop("cameras_used"))
    write_text_atomic(Path(output).with_suffix(".json"), json.dumps(quality, indent=2) + "\n")
    log.info("wrote %s", output)
    return Path(output)

"""The sync step: calibration + per-camera keypoints -> ``offsets.json`` (see :mod:`triangulate.sync`)."""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from capture.cameras.group import CameraGroup
from capture.keypoints import read_tracks
from triangulate.config import SyncConfig
from triangulate.offsets import save_offsets
from triangulate.people import choose_people
from triangulate.sync import sync_tracks

log = logging.getLogger(__name__)


def main(conf: SyncConfig, calibration: str | os.PathLike, sources, output: str | os.PathLike, *,
         layout: str | None = None, fps: float | Mapping[str, float] = 30.0,
         times: Mapping[str, np.ndarray] | None = None) -> Path:
    """The sync step: calibration + keypoint sources -> ``offsets.json`` (see :func:`sync_tracks`).

    Args:
        conf: the ``[sync]`` settings.
        calibration: the calibration file (TOML or Qualisys ``.qca``).
        sources: keypoint sources as :func:`capture.keypoints.read_tracks` takes them.
        output: the ``offsets.json`` to write.
        layout: keypoint layout of OpenPose / COCO-style sources.
        fps: every camera's frame rate, or ``{camera: fps}``.
        times: ``{camera: (F,) seconds}`` capture timestamps.

    Returns:
        ``output``.
    """
    cameras = CameraGroup.load(calibration)
    first = fps if not isinstance(fps, Mapping) else next(iter(fps.values()), 30.0)
    tracks = read_tracks(sources, fps=first, layout=layout, cameras=cameras, choose_people=choose_people)
    result = sync_tracks(cameras, tracks, conf, fps=fps, times=times)
    save_offsets(result, output)
    log.info("wrote %s", output)
    return Path(output)

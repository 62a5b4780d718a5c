"""From ``Tracks2D`` to ``Motion3D``."""

from __future__ import annotations

import logging

import numpy as np

from capture.camera import CameraGroup
from capture.errors import InputError
from capture.tracks import Tracks2D
from triangulate.dlt import reprojection_error, triangulate
from triangulate.motion import Motion3D

log = logging.getLogger(__name__)


def triangulate_tracks(cameras: CameraGroup, tracks: Tracks2D, name: str = "motion",
                       min_cameras: int = 2) -> tuple[Motion3D, dict]:
    """Triangulate every joint of every frame of ``tracks``.

    Cameras are matched by name, so the track files may list them in any order.

    Returns:
        The motion, and quality numbers: ``mean_reproj_error_px``, ``cameras_used`` (F, J) and
        ``reconstructed_fraction``.

    Raises:
        InputError: a track camera missing from the calibration.
    """
    missing = [c for c in tracks.camera_names if c not in cameras.names]
    if missing:
        raise InputError(f"tracks name cameras {missing} that the calibration does not have "
                         f"(calibration cameras: {list(cameras.names)})")
    cams = cameras.subset(tracks.camera_names)
    xyz = triangulate(cams, tracks.xy, tracks.score, min_cameras=min_cameras)
    err = reprojection_error(cams, xyz, tracks.xy)
    quality = {
        "mean_reproj_error_px": float(np.nanmean(err)) if np.isfinite(err).any() else float("nan"),
        "cameras_used": (tracks.score > 0).sum(0),
        "reconstructed_fraction": float(np.isfinite(xyz).all(-1).mean()),
    }
    log.info("triangulated %d frames x %d joints: %.1f%% reconstructed, mean reprojection error %.2f px",
             xyz.shape[0], xyz.shape[1], 100 * quality["reconstructed_fraction"], quality["mean_reproj_error_px"])
    return Motion3D(xyz, tracks.joint_names, tracks.fps, name), quality

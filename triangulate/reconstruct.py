"""From ``Tracks2D`` to ``Motion3D``: triangulation, refinement, filters and quality, as the config says."""

from __future__ import annotations

import logging

import numpy as np

from base.errors import InputError
from base.joints import COCO_BONES
from capture.cameras.group import CameraGroup
from capture.keypoints.tracks2d import Tracks2D
from triangulate.config import TriangulateConfig
from triangulate.dlt import Triangulation, triangulate_points
from triangulate.filters import butterworth, fill_gaps, gap_lengths, savitzky_golay
from triangulate.motion import Motion3D
from triangulate.observations import prepare, whitening
from triangulate.points import reprojection_error
from triangulate.quality import banded_inverse_trace_mm, pixel_noise, summary, uncertainty_mm
from triangulate.refine import clip_information, refine_clip
from triangulate.robust import triangulate_robust

log = logging.getLogger(__name__)


def _bones(joint_names) -> tuple[tuple[int, int], ...]:
    return tuple((joint_names.index(a), joint_names.index(b)) for a, b in COCO_BONES
                 if a in joint_names and b in joint_names)


def _triangulate(cams: CameraGroup, xy, score, conf: TriangulateConfig) -> Triangulation:
    if conf.robust:
        return triangulate_robust(cams, xy, score, conf)
    return triangulate_points(cams, xy, score, min_cameras=conf.min_cameras,
                              gauss_newton_iters=conf.gauss_newton_iters)


def _smooth(cams: CameraGroup, tracks: Tracks2D, score, tri: Triangulation, conf: TriangulateConfig,
            sigma_px: float) -> tuple[np.ndarray, np.ndarray]:
    """The clip-wide refinement, and its points' uncertainty (mm, ``(F, J)``, from the refinement's own
    information: reprojection and smoothness); gaps longer than ``max_gap_frames`` stay NaN."""
    obs = prepare(cams, tracks.xy, score)
    bones = _bones(tracks.joint_names) if conf.bone_lengths else ()
    used = np.moveaxis(tri.used, 0, -1).reshape(-1, len(cams))
    M = whitening(cams, obs.u)
    X, _ = refine_clip(cams, fill_gaps(tri.xyz), obs, M, used, conf, bones)
    unc = banded_inverse_trace_mm(clip_information(cams, X, obs, M, used, conf, sigma_px), X.shape[1])
    too_long = gap_lengths(~np.isfinite(tri.xyz).all(-1)) > conf.max_gap_frames
    X[too_long] = np.nan
    return X, unc


def _postprocess(xyz: np.ndarray, fps: float, conf: TriangulateConfig) -> np.ndarray:
    if conf.fill_gaps and not conf.smooth:
        xyz = fill_gaps(xyz, conf.max_gap_frames)
    if conf.filter == "butterworth":
        xyz = butterworth(xyz, fps, conf.filter_cutoff_hz)
    elif conf.filter == "savgol":
        xyz = savitzky_golay(xyz, conf.savgol_window_frames)
    return xyz


def triangulate_tracks(cameras: CameraGroup, tracks: Tracks2D, name: str = "motion",
                       conf: TriangulateConfig | None = None) -> tuple[Motion3D, dict]:
    """Reconstruct every joint of every frame of ``tracks``.

    Cameras are matched by name, so the track files may list them in any order.

    Args:
        cameras: the calibrated cameras (a superset of the tracks' cameras).
        tracks: ``(C, F, J, 2)`` 2D tracks.
        name: the motion's name.
        conf: the ``[triangulate]`` settings (None: its defaults).

    Returns:
        The motion and its quality: arrays ``cameras_used (F, J)``, ``reproj_error_px (C, F, J)`` (against the
        final points, with distortion), ``used (C, F, J)``, ``uncertainty_mm (F, J)``; numbers
        ``mean_reproj_error_px``, ``reconstructed_fraction``; and ``summary`` (JSON-ready, see
        :func:`triangulate.quality.summary`).

    Raises:
        InputError: a track camera missing from the calibration.
    """
    conf = TriangulateConfig() if conf is None else conf
    missing = [c for c in tracks.camera_names if c not in cameras.names]
    if missing:
        raise InputError(f"tracks name cameras {missing} that the calibration does not have "
                         f"(calibration cameras: {list(cameras.names)})")
    cams = cameras.subset(tracks.camera_names)
    score = np.where(tracks.score >= conf.min_score, tracks.score, 0.0)
    tri = _triangulate(cams, tracks.xy, score, conf)
    sigma = conf.pixel_noise_px or pixel_noise(tri.error_px, tri.used)
    sigma_or_1 = sigma if np.isfinite(sigma) else 1.0
    if conf.smooth:
        xyz, unc = _smooth(cams, tracks, score, tri, conf, sigma_or_1)
    else:
        xyz, unc = tri.xyz, uncertainty_mm(tri.covariance, sigma_or_1)
    xyz = _postprocess(xyz, tracks.fps, conf)
    used = tri.used & np.isfinite(xyz).all(-1)[None]
    err = reprojection_error(cams, xyz, tracks.xy)
    unc = np.where(np.isfinite(xyz).all(-1), unc, np.nan)
    report = summary(xyz, err, used, unc, tracks.joint_names, sigma)
    quality = {"cameras_used": used.sum(0), "reproj_error_px": err, "used": used, "uncertainty_mm": unc,
               "mean_reproj_error_px": report["mean_reproj_error_px"],
               "reconstructed_fraction": report["reconstructed_fraction"], "summary": report}
    log.info("triangulated %d frames x %d joints: %.1f%% reconstructed, mean reprojection error %s px",
             xyz.shape[0], xyz.shape[1], 100 * report["reconstructed_fraction"], report["mean_reproj_error_px"])
    return Motion3D(xyz, tracks.joint_names, tracks.fps, name), quality

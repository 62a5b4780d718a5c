"""From ``Tracks2D`` to ``Motion3D``: triangulation, refinement, filters and quality, as the config says."""

from __future__ import annotations

import logging

import numpy as np

from base.errors import InputError
from base.joints import COCO_BONES
from capture.cameras.group import CameraGroup
from capture.keypoints.tracks2d import Tracks2D
from triangulate.config import TriangulateConfig
from triangulate.dlt import Triangulation
from triangulate.filters import butterworth, fill_gaps, gap_lengths, savitzky_golay
from triangulate.motion import Motion3D
from triangulate.observations import prepare, whitening
from triangulate.planar_quality import triangulate_points, triangulate_robust
from triangulate.points import reprojection_error
from triangulate.quality import (
    banded_inverse_trace_mm,
    camera_medians,
    drifted_cameras,
    pixel_noise,
    summary,
    uncertainty_mm,
)
from triangulate.refine import clip_information, refine_clip
from triangulate.swaps import describe, fix_swaps

log = logging.getLogger(__name__)

_SAME_POSE_M = 1e-3  # cameras whose centres all lie within this distance (m) have no baseline to triangulate from


def check_reconstructible(cams: CameraGroup, tracks: Tracks2D, score: np.ndarray, conf: TriangulateConfig) -> None:
    """Refuse input that cannot give a single 3D point: no frames, one camera, nothing seen by two cameras, or
    every camera at one position. Raises InputError with the reason."""
    needed = max(conf.min_cameras, 2)
    if tracks.n_frames == 0 or not tracks.joint_names:
        raise InputError(f"nothing to triangulate: the keypoints have {tracks.n_frames} frames and "
                         f"{len(tracks.joint_names)} joints")
    if len(cams) < needed:
        raise InputError(f"triangulating needs at least {needed} cameras (min_cameras), the keypoints have "
                         f"{len(cams)}: {list(cams.names)}")
    seen = (score > 0) & np.isfinite(tracks.xy).all(-1)
    if not (seen.sum(0) >= needed).any():
        per_camera = ", ".join(f"{n} {int(s)}" for n, s in zip(cams.names, seen.sum((1, 2))))
        raise InputError(f"no joint in any frame is seen by {needed} or more cameras with a score above "
                         f"min_score = {conf.min_score} (usable observations per camera: {per_camera}): the "
                         "keypoints are all missing (NaN) or all of zero score")
    centres = cams.centers
    if np.linalg.norm(centres - centres[0], axis=1).max() < _SAME_POSE_M:
        raise InputError(f"the cameras {list(cams.names)} all sit at one position (centres within "
                         f"{1000 * _SAME_POSE_M:g} mm): without a baseline nothing can be triangulated; check the "
                         "calibration's extrinsics")


def _warn_quality(tri: Triangulation, xyz: np.ndarray, seen: np.ndarray, cams: CameraGroup,
                  conf: TriangulateConfig) -> None:
    """Say so on the console when the gate dropped a large share or much stayed unreconstructed; fail when
    nothing was reconstructed."""
    missing = 1.0 - float(np.isfinite(xyz).all(-1).mean())
    if missing >= 1.0:
        raise InputError("nothing was reconstructed: no joint had enough consistent cameras (the views disagree "
                         "beyond the robust gate everywhere, or the calibration does not match the keypoints)")
    if missing > conf.warn_missing_fraction:
        log.warning("only %.1f%% of the joint-frames were reconstructed (warning when more than %.0f%% are "
                    "missing)", 100 * (1 - missing), 100 * conf.warn_missing_fraction)
    n_seen = seen.sum((1, 2))
    dropped = (seen & ~tri.used).sum((1, 2))
    share = dropped.sum() / max(int(n_seen.sum()), 1)
    if conf.robust and share > conf.warn_dropped_fraction:
        per_camera = ", ".join(f"{n} {100 * d / max(s, 1):.0f}%" for n, d, s in zip(cams.names, dropped, n_seen))
        log.warning("the robust gate dropped %.1f%% of the observations (warning above %.0f%%; per camera: %s); "
                    "a poor calibration or detector shows here, see triangulate.gate", 100 * share,
                    100 * conf.warn_dropped_fraction, per_camera)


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


_AUTO_MIN_FRAMES = 10     # smooth = auto needs a clip at least this long
_AUTO_MAX_STEP = 0.5      # ... whose frame-to-frame motion is below this share of its motion over half the clip
_AUTO_MIN_NOISE_PX = 0.5  # ... and whose reprojection residuals show at least this much 2D noise (px)


def wants_smoothing(xyz: np.ndarray, conf: TriangulateConfig, sigma_px: float) -> tuple[bool, str]:
    """Whether to run the clip-wide refinement, and why: ``conf.smooth`` when it is a bool; for ``"auto"``, yes
    when ``xyz (F, J, 3)`` has 10+ frames, its median frame-to-frame step is less than half its median
    displacement over half the clip (a motion, not a set of unrelated poses), and the measured 2D noise
    ``sigma_px`` is at least 0.5 px (noise-free input has nothing to smooth)."""
    if conf.smooth != "auto":
        return bool(conf.smooth), "set in the config"
    if not sigma_px >= _AUTO_MIN_NOISE_PX:
        return False, f"auto: measured 2D noise {sigma_px:.2g} px, below {_AUTO_MIN_NOISE_PX} px"
    f = xyz.shape[0]
    if f < _AUTO_MIN_FRAMES:
        return False, f"auto: {f} frames, fewer than {_AUTO_MIN_FRAMES}"
    with np.errstate(invalid="ignore"):
        step = np.nanmedian(np.linalg.norm(np.diff(xyz, axis=0), axis=-1))
        far = np.nanmedian(np.linalg.norm(xyz[f // 2:] - xyz[:f - f // 2], axis=-1))
    ratio = step / far if far > 0 else np.nan
    if not np.isfinite(ratio):
        return False, "auto: too few joints reconstructed in consecutive frames"
    verdict = ratio < _AUTO_MAX_STEP
    return bool(verdict), (f"auto: frame-to-frame motion is {100 * ratio:.0f}% of the motion over half the clip "
                           f"({'below' if verdict else 'not below'} {100 * _AUTO_MAX_STEP:.0f}%)")


def _postprocess(xyz: np.ndarray, fps: float, conf: TriangulateConfig, smoothed: bool) -> np.ndarray:
    if conf.fill_gaps and not smoothed:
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

    Left/right swaps of one camera are undone first (``conf.fix_swaps``, :mod:`triangulate.swaps`; the
    quality summary counts them per camera in ``swapped_frames``); a warning says when the robust gate dropped
    more than ``warn_dropped_fraction`` of the observations or more than ``warn_missing_fraction`` of the
    joint-frames stayed unreconstructed, and names a camera that reprojects far worse than the others
    (:func:`triangulate.quality.drifted_cameras`: a calibration that moved, which ``[refine]`` can fix).

    Raises:
        InputError: a track camera missing from the calibration; nothing reconstructible (no frames, fewer
            than 2 cameras, no joint seen by 2 cameras with a positive score, all cameras at one position), or
            nothing reconstructed.
    """
    conf = TriangulateConfig() if conf is None else conf
    missing = [c for c in tracks.camera_names if c not in cameras.names]
    if missing:
        raise InputError(f"tracks name cameras {missing} that the calibration does not have "
                         f"(calibration cameras: {list(cameras.names)})")
    cams = cameras.subset(tracks.camera_names)
    score = np.where(tracks.score >= conf.min_score, tracks.score, 0.0)
    check_reconstructible(cams, tracks, score, conf)
    swapped = np.zeros(tracks.xy.shape[:2], dtype=bool)
    if conf.fix_swaps:
        xy, score, swapped = fix_swaps(cams, tracks.xy, score, tracks.joint_names)
        for line in describe(swapped, cams.names):
            log.warning("%s", line)
        tracks = Tracks2D(xy, np.where(np.isfinite(xy).all(-1), score, 0.0), tracks.joint_names,
                          tracks.camera_names, tracks.fps)
    tri = _triangulate(cams, tracks.xy, score, conf)
    sigma = conf.pixel_noise_px or pixel_noise(tri.error_px, tri.used)
    sigma_or_1 = sigma if np.isfinite(sigma) else 1.0
    smoothed, reason = wants_smoothing(tri.xyz, conf, sigma)
    log.info("clip-wide smoothing %s (%s)", "on" if smoothed else "off", reason)
    if smoothed:
        xyz, unc = _smooth(cams, tracks, score, tri, conf, sigma_or_1)
    else:
        xyz, unc = tri.xyz, uncertainty_mm(tri.covariance, sigma_or_1)
    xyz = _postprocess(xyz, tracks.fps, conf, smoothed)
    _warn_quality(tri, xyz, (score > 0) & np.isfinite(tracks.xy).all(-1), cams, conf)
    used = tri.used & np.isfinite(xyz).all(-1)[None]
    err = reprojection_error(cams, xyz, tracks.xy)
    medians = camera_medians(err, used)
    for line in drifted_cameras(medians, cams.names):
        log.warning("%s", line)
    unc = np.where(np.isfinite(xyz).all(-1), unc, np.nan)
    report = summary(xyz, err, used, unc, tracks.joint_names, sigma)
    report["median_reproj_error_px_per_camera"] = {n: None if not np.isfinite(m) else round(float(m), 4)
                                                   for n, m in zip(cams.names, medians)}
    report["smoothed"], report["smoothing_reason"] = smoothed, reason
    report["swapped_frames"] = {n: int(k) for n, k in zip(cams.names, swapped.sum(1))}
    quality = {"cameras_used": used.sum(0), "reproj_error_px": err, "used": used, "uncertainty_mm": unc,
               "mean_reproj_error_px": report["mean_reproj_error_px"],
               "reconstructed_fraction": report["reconstructed_fraction"], "summary": report}
    log.info("triangulated %d frames x %d joints: %.1f%% reconstructed, mean reprojection error %s px",
             xyz.shape[0], xyz.shape[1], 100 * report["reconstructed_fraction"], report["mean_reproj_error_px"])
    return Motion3D(xyz, tracks.joint_names, tracks.fps, name), quality

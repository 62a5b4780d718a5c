"""Calibration accuracy against known cameras: focal, principal point, rotation, centre and scale errors.

No similarity alignment is done: the two groups are compared in their common world frame, or (``frame=
"first_camera"``) both re-expressed in the frame of their first camera, which is the world frame
``calibrate_rig`` declares by default.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from base.poses import centers, compose, invert, rotation_angle_deg
from capture.cameras.group import CameraGroup


@dataclass(frozen=True, eq=False)
class CameraErrors:
    """Per-camera errors of an estimate, each ``(C,)``: focal (%), principal point (px), rotation (deg),
    centre (mm); and ``scale``, the ratio of the estimate's camera-centre spread to the truth's."""

    focal_pct: np.ndarray
    principal_px: np.ndarray
    rotation_deg: np.ndarray
    center_mm: np.ndarray
    scale: float


def _in_first_camera_frame(cams: CameraGroup) -> np.ndarray:
    """``(C, 3, 4)`` ``cam_from_cam0``: the poses re-expressed in the first camera's frame."""
    return compose(cams.cam_from_world, invert(cams.cam_from_world[0]))


def camera_errors(estimated: CameraGroup, truth: CameraGroup, frame: str = "world") -> CameraErrors:
    """Errors of ``estimated`` against ``truth`` (same cameras, matched by name).

    Args:
        estimated, truth: the groups; ``truth`` may hold more cameras.
        frame: ``"world"`` (compare as given) or ``"first_camera"`` (both in their first camera's frame).

    Raises:
        ValueError: a camera of ``estimated`` missing from ``truth``, or an unknown ``frame``.
    """
    if frame not in ("world", "first_camera"):
        raise ValueError(f"frame must be 'world' or 'first_camera', got {frame!r}")
    truth = truth.subset(list(estimated.names))
    pose_e, pose_t = estimated.cam_from_world, truth.cam_from_world
    if frame == "first_camera":
        pose_e, pose_t = _in_first_camera_frame(estimated), _in_first_camera_frame(truth)
    f_e, f_t = estimated.K[:, [0, 1], [0, 1]], truth.K[:, [0, 1], [0, 1]]
    focal = 100 * np.abs(f_e / f_t - 1).max(axis=1)
    principal = np.linalg.norm(estimated.K[:, :2, 2] - truth.K[:, :2, 2], axis=1)
    rotation = rotation_angle_deg(pose_e[:, :, :3], pose_t[:, :, :3])
    c_e, c_t = centers(pose_e), centers(pose_t)
    center = 1000 * np.linalg.norm(c_e - c_t, axis=1)
    spread_t = np.linalg.norm(c_t - c_t.mean(0), axis=1).sum()
    scale = float(np.linalg.norm(c_e - c_e.mean(0), axis=1).sum() / spread_t) if spread_t > 0 else float("nan")
    return CameraErrors(focal, principal, rotation, center, scale)


def compare_cameras(estimated: CameraGroup, truth: CameraGroup, rms_px: float | None = None,
                    frame: str = "world") -> dict:
    """The demo's calibration numbers: worst-camera errors of ``estimated`` against ``truth``.

    Returns:
        ``{"rms_px", "focal_error_pct", "rotation_error_deg", "center_error_mm"}``: ``rms_px`` as given
        (the calibration's reprojection RMS, None when not given), the rest the largest over cameras, rounded.
    """
    err = camera_errors(estimated, truth, frame)
    return {"rms_px": None if rms_px is None else round(float(rms_px), 4),
            "focal_error_pct": round(float(err.focal_pct.max()), 4),
            "rotation_error_deg": round(float(err.rotation_deg.max()), 4),
            "center_error_mm": round(float(err.center_mm.max()), 3)}

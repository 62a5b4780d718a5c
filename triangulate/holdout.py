"""The leave-one-camera-out error: how well a calibration + triangulation explains real footage, without truth.

For each camera in turn, the limb joints are triangulated from the *other* cameras, projected into it with its
calibration, and compared with that camera's own detections: the median pixel distance over the observations
with score >= ``score_gate``. The yardstick is the mean of the per-camera medians (METHOD.md, "How accuracy is
measured"). A camera never checks a point it helped to make, so a method cannot look good by fitting noise, and
a miscalibrated camera shows up as a large median of its own.

The triangulation is a parameter (a :data:`Method`): :func:`plain_dlt` is the baseline (unweighted linear DLT
over the observations with score >= 0.3), :func:`configured` runs mitori's :func:`triangulate_tracks` with a
``[triangulate]`` config (the default one unless given).

The score gate (0.3, :data:`BASELINE_MIN_SCORE`) is the yardstick's protocol, not a ``[triangulate]``
setting: it decides which detections are compared, whatever the method under test ignores or keeps.

Which person: the yardstick takes :class:`~capture.keypoints.tracks2d.Tracks2D`, one person per camera and
frame, and compares exactly those detections. The protocol (issues 12 and 13) compares *the most confident
person in the frame*: read the tracks with the default chooser, ``tracks_from_detections(detections, names,
fps)``, which keeps the person with the highest summed confidence. (``choose_people=triangulate.choose_people``,
as ``mitori triangulate`` passes it, instead keeps the person who is consistent across cameras, see
:mod:`triangulate.people`. On the Pose2Sim demo's OpenPose JSON the two choices differ in one frame: in camera
1's frame 37 OpenPose split the subject into two partial detections and the bystander is the most confident
person.)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from base.errors import InputError
from base.joints import LIMB_JOINTS, PARTS_8, LimbPart
from capture.cameras.group import CameraGroup
from capture.keypoints.tracks2d import Tracks2D
from triangulate.config import PLAIN_DLT, TriangulateConfig
from triangulate.points import triangulate
from triangulate.reconstruct import triangulate_tracks

#: ``method(cameras, tracks) -> xyz``: ``tracks`` holds the cameras of ``cameras`` (same order), ``(C, F, J, 2)``;
#: returns ``(F, J, 3)`` metres, NaN where a joint was not reconstructed.
Method = Callable[[CameraGroup, Tracks2D], np.ndarray]

BASELINE_MIN_SCORE = 0.3


def plain_dlt(score_gate: float = BASELINE_MIN_SCORE) -> Method:
    """The baseline: unweighted linear DLT of the observations with score >= ``score_gate`` (2+ cameras; no
    robust gate, no Gauss-Newton step: :data:`triangulate.config.PLAIN_DLT`)."""
    def method(cameras: CameraGroup, tracks: Tracks2D) -> np.ndarray:
        return triangulate(cameras, tracks.xy, (tracks.score >= score_gate).astype(float), PLAIN_DLT)

    method.__name__ = f"plain_dlt(score_gate={score_gate})"
    return method


def configured(conf: TriangulateConfig | None = None) -> Method:
    """mitori's triangulation (:func:`~triangulate.reconstruct.triangulate_tracks`) with ``conf`` (default: the
    schema's defaults)."""
    conf = conf or TriangulateConfig()

    def method(cameras: CameraGroup, tracks: Tracks2D) -> np.ndarray:
        return triangulate_tracks(cameras, tracks, conf=conf)[0].xyz

    method.__name__ = "triangulate_tracks"
    return method


@dataclass(frozen=True, eq=False)
class HoldoutError:
    """The leave-one-camera-out error.

    Attributes:
        camera_names: ``(C,)`` the cameras, each left out in turn.
        median_px: ``(C,)`` median distance between a camera's detections and the projections of the joints
            triangulated without it, pixels; NaN where nothing could be compared.
        compared: ``(C,)`` number of observations each median is over.
        frames: ``(start, stop)`` the frames measured.
    """

    camera_names: tuple[str, ...]
    median_px: np.ndarray
    compared: np.ndarray
    frames: tuple[int, int]

    @property
    def mean_px(self) -> float:
        """The yardstick: the mean of the per-camera medians (cameras with nothing compared are left out)."""
        ok = np.isfinite(self.median_px)
        return float(self.median_px[ok].mean()) if ok.any() else float("nan")


def _limb_subset(tracks: Tracks2D, joints, frames: tuple[int, int]) -> Tracks2D:
    missing = [j for j in joints if j not in tracks.joint_names]
    if missing:
        raise InputError(f"the tracks have no joints {missing} (they have {list(tracks.joint_names)})")
    idx = [tracks.joint_names.index(j) for j in joints]
    start, stop = frames
    return Tracks2D(tracks.xy[:, start:stop][:, :, idx], tracks.score[:, start:stop][:, :, idx], tuple(joints),
                    tracks.camera_names, tracks.fps)


def _frame_range(frames, n_frames: int) -> tuple[int, int]:
    start, stop = (0, n_frames) if frames is None else (int(frames[0]), int(frames[1]))
    if not (0 <= start < stop <= n_frames):
        raise ValueError(f"frames: expected 0 <= start < stop <= {n_frames}, got {frames}")
    return start, stop


def leave_one_camera_out(cameras: CameraGroup, tracks: Tracks2D, method: Method | None = None, *,
                         joints=LIMB_JOINTS, score_gate: float = BASELINE_MIN_SCORE,
                         frames: tuple[int, int] | None = None) -> HoldoutError:
    """The leave-one-camera-out error of ``method`` on ``tracks`` (see the module docstring).

    Args:
        cameras: the calibrated cameras (a superset of the tracks' cameras, matched by name).
        tracks: ``(C, F, J, 2)`` one person per camera and frame; C >= 3, so that 2 cameras remain.
        method: the triangulation (default :func:`plain_dlt`); it sees only ``joints`` and ``frames``.
        joints: the joints triangulated and compared (default: the 12 limb joints).
        score_gate: a left-out camera's detections with a lower score are not compared.
        frames: ``(start, stop)`` frame range, e.g. ``(50, 100)`` to measure where a refinement did not fit.

    Returns:
        :class:`HoldoutError` with the per-camera medians (``mean_px`` is the yardstick).

    Raises:
        InputError: fewer than 3 cameras, a joint the tracks lack, or a camera the calibration lacks.
        ValueError: a bad frame range.
    """
    method = method or plain_dlt()
    if len(tracks.camera_names) < 3:
        raise InputError(f"leaving one camera out needs at least 3 cameras, got {list(tracks.camera_names)}")
    missing = [c for c in tracks.camera_names if c not in cameras.names]
    if missing:
        raise InputError(f"tracks name cameras {missing} that the calibration lacks ({list(cameras.names)})")
    span = _frame_range(frames, tracks.n_frames)
    sub = _limb_subset(tracks, joints, span)
    cams = cameras.subset(sub.camera_names)
    medians, counts = [], []
    for c in range(len(cams)):
        others = [k for k in range(len(cams)) if k != c]
        rest = Tracks2D(sub.xy[others], sub.score[others], sub.joint_names,
                        tuple(sub.camera_names[k] for k in others), sub.fps)
        xyz = np.asarray(method(cams.subset(others), rest), dtype=float)
        err = np.linalg.norm(cams.subset([c]).project(xyz)[0] - sub.xy[c], axis=-1)
        ok = np.isfinite(err) & (sub.score[c] >= score_gate)
        medians.append(float(np.median(err[ok])) if ok.any() else np.nan)
        counts.append(int(ok.sum()))
    return HoldoutError(sub.camera_names, np.array(medians), np.array(counts), span)


def bone_length_sd(xyz: np.ndarray, joint_names, parts: tuple[LimbPart, ...] = PARTS_8) -> dict[str, float]:
    """Standard deviation over the frames of each limb segment's length, metres (NaN frames left out).

    A rigid segment keeps its length, so the SD measures the triangulation's jitter and errors.

    Args:
        xyz: ``(F, J, 3)`` metres.
        joint_names: ``(J,)`` names; parts whose joints are missing are skipped.
        parts: the segments (default the 8 limb parts: upper arms, forearms, thighs, shins).

    Returns:
        ``{part name: SD in metres}`` (NaN for a part seen in fewer than 2 frames).
    """
    names = list(joint_names)
    out = {}
    for part in parts:
        if part.proximal in names and part.distal in names:
            length = np.linalg.norm(xyz[:, names.index(part.proximal)] - xyz[:, names.index(part.distal)], axis=-1)
            length = length[np.isfinite(length)]
            out[part.name] = float(np.std(length)) if length.size >= 2 else float("nan")
    return out

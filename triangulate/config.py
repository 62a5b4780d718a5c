"""The ``[triangulate]`` config table, camera sync's (:class:`SyncConfig`) and the rig refined from the subject's
(:class:`SelfCalConfig`, the ``[refine]`` table of a run: :class:`RefineConfig`): every default of the triangulate
stage lives here.

The library reads its settings from these objects (``triangulate(..., conf)``, ``refine_clip(..., conf)``,
``sync_tracks(..., conf)``, ``refine_rig(..., conf)``).
``huber_px`` of earlier versions is read as ``loss_scale_px`` (with ``loss = "huber"``, the default).
"""

from __future__ import annotations

import re
from typing import Literal

from pydantic import Field, field_validator, model_validator

from base.config import StageConfig
from base.losses import Loss


class TriangulateConfig(StageConfig):
    """How 2D tracks become 3D joints."""

    min_cameras: int = Field(2, ge=2, description="fewest (consistent) cameras that must see a joint to triangulate it")
    min_score: float = Field(0.0, ge=0.0, le=1.0, description="observations with a lower confidence are ignored")
    robust: bool = Field(True, description="drop cameras beyond the gate, keeping the largest consistent set")
    gate: Literal["noise", "fixed"] = Field("noise", description="robust gate: noise = gate_sigmas x the measured "
                                            "noise of each camera and joint; fixed = max_reproj_error_px")
    gate_sigmas: float = Field(4.0, gt=0.0, description="noise gate, in robust standard deviations of the camera's "
                               "reprojection error for that joint (from the median)")
    min_gate_px: float = Field(3.0, gt=0.0, description="smallest noise gate (px), so that near noise-free data "
                               "is not gated at 0")
    max_reproj_error_px: float = Field(10.0, gt=0.0, description="the fixed robust gate (gate = fixed), and the "
                                       "noise gate where no noise could be measured (px)")
    fix_swaps: bool = Field(True, description="find frames where one camera's left/right labels are mirrored "
                            "(from the other cameras; 3+ cameras) and swap them back")
    warn_dropped_fraction: float = Field(0.1, ge=0.0, le=1.0, description="warn when the robust gate drops more "
                                         "than this share of the observations")
    warn_missing_fraction: float = Field(0.5, ge=0.0, le=1.0, description="warn when more than this share of "
                                         "the joint-frames could not be reconstructed")
    gauss_newton_iters: int = Field(1, ge=0, le=20,
                                    description="Gauss-Newton steps on the pixel reprojection error after the DLT")
    smooth: bool | Literal["auto"] = Field("auto", description="refine the whole clip jointly: reprojection + "
                                           "smoothness (+ bones); auto: when the frames are a smooth motion "
                                           "(10+ frames that move little from one to the next)")
    smooth_derivative: Literal["velocity", "acceleration", "jerk"] = Field(
        "acceleration", description="the derivative whose size the smoothness term penalises")
    smooth_sigma_mm: float = Field(1.5, gt=0.0, description="expected per-frame finite difference of that "
                                   "derivative (mm per frame^d); smaller is smoother")
    loss: Loss = Field("huber", description="robust loss of the refinement's reprojection errors: linear, huber, "
                       "soft_l1 or cauchy")
    loss_scale_px: float = Field(3.0, gt=0.0, description="reprojection error where the robust loss starts to "
                                 "discount, in the refinement (px; huber: linear beyond it)")
    bone_lengths: bool = Field(True, description="in the refinement, keep each bone near its median length "
                               "over the clip")
    bone_sigma_mm: float = Field(10.0, gt=0.0, description="allowed deviation of a bone from its median length (mm)")
    refine_iterations: int = Field(4, ge=1, le=50, description="Gauss-Newton iterations of the clip-wide refinement")
    max_gap_frames: int = Field(10, ge=0, description="longest run of missing frames that smoothing or gap "
                                "filling may bridge (frames); longer gaps stay NaN")
    fill_gaps: bool = Field(False, description="without smoothing, linearly interpolate gaps up to max_gap_frames")
    filter: Literal["none", "butterworth", "savgol"] = Field("none", description="low-pass filter of the "
                                                             "trajectories after triangulation")
    filter_cutoff_hz: float = Field(6.0, gt=0.0, description="Butterworth cutoff frequency (Hz)")
    savgol_window_frames: int = Field(9, ge=3, description="Savitzky-Golay window (frames, odd)")
    pixel_noise_px: float = Field(0.0, ge=0.0, description="2D noise for the 3D uncertainty estimate (px); "
                                  "0 estimates it from the residuals")

    @model_validator(mode="before")
    @classmethod
    def _earlier_keys(cls, data):
        if isinstance(data, dict) and "huber_px" in data:
            data = {k: v for k, v in data.items() if k != "huber_px"} | {"loss_scale_px": data["huber_px"]}
        return data

    @property
    def smooth_sigma_m(self) -> float:
        """``smooth_sigma_mm`` in metres (per frame^d)."""
        return self.smooth_sigma_mm / 1000.0

    @property
    def bone_sigma_m(self) -> float:
        """``bone_sigma_mm`` in metres."""
        return self.bone_sigma_mm / 1000.0



class SyncConfig(StageConfig):
    """How per-camera time offsets are found from the subject's motion (``mitori sync``, :mod:`triangulate.sync`)."""

    reference: str = Field("", description="camera whose clock the others are aligned to (empty: the first camera)")
    max_offset_frames: float = Field(20.0, gt=0.0, le=1000.0, allow_inf_nan=False,
                                     description="largest offset searched either way (reference frames)")
    min_score: float = Field(0.3, ge=0.0, le=1.0, allow_inf_nan=False,
                             description="observations with a lower confidence are ignored")
    smoothing_frames: float = Field(1.0, ge=0.5, le=5.0, allow_inf_nan=False,
                                    description="std of the Gaussian kernel the tracks are read through (frames of "
                                    "the slowest camera)")
    max_uncertainty_frames: float = Field(0.25, gt=0.0, allow_inf_nan=False,
                                          description="an offset less certain than this (one standard deviation, "
                                          "frames) is reported as ambiguous")
    min_motion_px: float = Field(0.2, ge=0.0, allow_inf_nan=False,
                                 description="a camera whose joints move less than this (median px per frame) is "
                                 "reported as ambiguous")
    sweeps: int = Field(3, ge=1, le=10, description="rounds of refining each camera's offset with the others fixed")
    max_frames: int = Field(1500, ge=10, description="reference frames the refinement is evaluated on (evenly "
                            "spaced when there are more)")



class SelfCalConfig(StageConfig):
    """How a rig is refined from the subject's 2D joints (``mitori calibrate refine``, :mod:`triangulate.selfcal`)."""

    solver: Literal["schur", "scipy", "pycolmap"] = Field(
        "schur", description="bundle adjuster: schur (Levenberg-Marquardt, points eliminated), scipy "
        "(least_squares, sparse Jacobian) or pycolmap (Ceres)")
    robust_loss: Loss = Field("cauchy", description="robust loss of the reprojection errors: linear, huber, soft_l1, "
                       "cauchy")
    robust_scale_px: float = Field(4.0, gt=0.0, description="reprojection error where the loss starts to discount "
                                 "(px)")
    score_gate: float = Field(0.5, ge=0.0, le=1.0, description="observations with a lower confidence are ignored")
    refine_focal: bool = Field(False, description="also refine one focal-length factor per camera")
    min_frames: int = Field(10, ge=2, description="fewest frames with a triangulated joint; fewer is refused")
    min_motion_mm: float = Field(20.0, ge=0.0, description="the joints must move at least this much (median over "
                                 "joints of the RMS distance from their mean position, mm); less is refused")
    min_observations: int = Field(30, ge=6, description="fewest usable observations per camera")
    max_evaluations: int = Field(200, ge=5, description="most residual evaluations of the solver")

    @property
    def min_motion_m(self) -> float:
        return self.min_motion_mm / 1000.0


_FRAMES = re.compile(r"^(\d*):(\d*)$")


def parse_frames(spec: str) -> slice:
    """``"A:B"`` -> ``slice(A, B)`` (either end may be left out; ``""`` is every frame); ValueError otherwise."""
    if not spec:
        return slice(None)
    match = _FRAMES.match(spec)
    start, stop = (int(v) if v else None for v in match.groups()) if match else (None, None)
    if not match or (start is not None and stop is not None and stop <= start):
        raise ValueError(f"frames {spec!r}: expected A:B with A < B, e.g. 0:50")
    return slice(start, stop)


class _RunKeys(StageConfig):
    """The keys of ``[refine]`` that only a run has (first in the table: a base listed last comes first)."""

    enabled: bool = Field(False, description="refine the rig's camera poses from the subject's 2D joints before "
                          "triangulating (a bumped tripod, a drifted calibration)")
    trials: list[str] = Field(default_factory=list, description="trials whose joints the rig is refined from, "
                              "their frames pooled (empty: every trial)")
    frames: str = Field("", description="frames A:B (A to B-1) of each of those trials, as --frames of mitori "
                        "calibrate refine (empty: every frame)")
    max_frames: int = Field(300, ge=0, description="most frames refined from, evenly spaced over the pooled "
                            "frames when there are more (said on the console); 0: every frame")


class RefineConfig(SelfCalConfig, _RunKeys):
    """The ``[refine]`` table of a run: the rig refined from the subject's 2D joints before triangulating.

    Every trial is triangulated with the refined rig (``<out_dir>/refine/calibration.toml``); the keys after
    ``frames`` are :class:`SelfCalConfig`'s, as ``mitori calibrate refine`` takes them.
    """

    @field_validator("frames")
    @classmethod
    def _frame_range(cls, value: str) -> str:
        parse_frames(value)
        return value

    @property
    def frame_slice(self) -> slice:
        """``frames`` as a slice of a trial's frames."""
        return parse_frames(self.frames)

    @property
    def solver_config(self) -> SelfCalConfig:
        """The settings :func:`triangulate.selfcal.refine_rig` takes (this table without the run's keys)."""
        return SelfCalConfig(**self.model_dump(exclude=set(_RunKeys.model_fields)))


#: The plain linear DLT (no robust gate, no Gauss-Newton step): the baseline of the benchmarks and the
#: leave-one-camera-out yardstick, and the inner triangulation of camera sync.
PLAIN_DLT = TriangulateConfig(robust=False, gauss_newton_iters=0)

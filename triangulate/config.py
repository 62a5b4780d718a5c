"""The ``[triangulate]`` config table, and camera sync's (:class:`SyncConfig`): every default of the triangulate
stage lives here.

The library reads its settings from these objects (``triangulate(..., conf)``, ``refine_clip(..., conf)``,
``sync_tracks(..., conf)``).
``huber_px`` of earlier versions is read as ``loss_scale_px`` (with ``loss = "huber"``, the default).
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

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

#: The plain linear DLT (no robust gate, no Gauss-Newton step): the baseline of the benchmarks and the
#: leave-one-camera-out yardstick, and the inner triangulation of camera sync.
PLAIN_DLT = TriangulateConfig(robust=False, gauss_newton_iters=0)

"""The ``[match]`` config table. Fit defaults come from :class:`match.viewpoint.FitOptions` (their one home)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from capture.settings import StageConfig
from match.viewpoint import FitOptions

_FIT = FitOptions()


class MatchConfig(StageConfig):
    """How clicked broadcast frames are matched against the teaching set (defaults: the paper's method)."""

    parts: Literal[4, 8] = Field(4, description="body parts fitted: 4 (paper: upper arms, thighs) or 8 (+ forearms, shins)")
    residual: Literal["line", "point"] = Field("line", description="line: distance to the clicked centreline (paper); point: joint to joint")
    smoothing: Literal["3tap", "none"] = Field("3tap", description="3tap: mean score of neighbouring teaching frames (paper); none")
    sigma_img_px: float = Field(_FIT.sigma_img_px, gt=0, description="expected click error (px): weighs the fit's priors")
    sigma_rot_rad: float = Field(_FIT.sigma_rot_rad, gt=0, description="prior std of the rotation about the closed-form start (rad)")
    sigma_log_scale: float = Field(_FIT.sigma_log_scale, gt=0, description="prior std of log(scale) about the start")
    sigma_t_px: float = Field(_FIT.sigma_t_px, gt=0, description="prior std of the image translation about the start (px)")
    max_iter: int = Field(_FIT.max_iter, ge=0, description="Lowe/Gauss-Newton iterations at most")
    mirror_start: bool = Field(_FIT.mirror_start, description="also fit from the depth-flipped start, keep the better")

    def fit_options(self) -> FitOptions:
        """The viewpoint-fit options this table sets."""
        keys = ("sigma_img_px", "sigma_rot_rad", "sigma_log_scale", "sigma_t_px", "max_iter", "mirror_start")
        return FitOptions(**{k: getattr(self, k) for k in keys})

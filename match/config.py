"""The ``[match]`` config table. Defaults come from :data:`match.presets.DEFAULT` (their one home); ``preset =
"paper"`` fills every method key that is not set explicitly with the paper's value (:data:`match.presets.PAPER`)."""

from __future__ import annotations

from typing import ClassVar, Literal

from pydantic import Field, model_validator

from base.config import StageConfig
from match.presets import DEFAULT, PAPER, IndexOptions, MatchSettings, ViterbiOptions
from match.viewpoint import FitOptions

_D, _FIT, _IX, _VT = DEFAULT, DEFAULT.fit, DEFAULT.index, DEFAULT.viterbi
#: The keys a preset decides, and each preset's values for them.
PRESET_KEYS = ("parts", "residual", "score", "smoothing", "swap", "robust", "camera", "max_iter", "index")


def _preset_values(s: MatchSettings) -> dict:
    return {"parts": s.parts, "residual": s.residual, "score": s.score, "smoothing": s.smoothing, "swap": s.swap,
            "robust": s.fit.robust, "camera": s.fit.camera, "max_iter": s.fit.max_iter, "index": s.index.mode}


_PRESETS = {"default": _preset_values(DEFAULT), "paper": _preset_values(PAPER)}


class MatchConfig(StageConfig):
    """How clicked broadcast frames are matched against the teaching set (default: ours; preset "paper")."""

    #: Shown commented out in config templates, so that the preset decides them until a user sets one.
    TEMPLATE_COMMENTED: ClassVar[tuple[str, ...]] = PRESET_KEYS

    preset: Literal["default", "paper"] = Field("default", description="default: ours (measured better); paper: the paper's method exactly (keys set explicitly still win)")
    parts: Literal[4, 8, "all"] = Field(_D.parts, description="body parts fitted: 4 (paper: upper arms, thighs), 8 (+ forearms, shins) or \"all\" (+ torso sides)")
    residual: Literal["line", "point", "normal_tangential"] = Field(_D.residual, description="line: distance to the clicked centreline (paper); point: joint to joint; normal_tangential: point split across/along the part")
    tangential_weight: float = Field(_D.tangential_weight, gt=0, le=1, description="normal_tangential: weight of the along-part component (0-1]")
    score: Literal["e_n", "rss"] = Field(_D.score, description="what ranks the teaching frames: e_n, the sum of each part's RMS residual (paper); rss, the root of the fit's own objective (px)")
    smoothing: Literal["none", "3tap", "viterbi"] = Field(_D.smoothing, description="3tap: mean score of neighbouring teaching frames (paper); viterbi: a clip's frames jointly; none")
    swap: bool = Field(_D.swap, description="also score the left/right-swapped labels and keep the better reading")
    swap_penalty_px: float = Field(_D.swap_penalty_px, ge=0, description="added to the swapped reading's score (px)")
    camera: Literal["weak", "perspective"] = Field(_FIT.camera, description="weak: scaled orthographic (6 DOF); perspective: + focal length with a prior")
    focal_prior_px: float = Field(_FIT.focal_prior_px, gt=0, description="perspective: prior mean of the focal length (px)")
    sigma_log_focal: float = Field(_FIT.sigma_log_focal, gt=0, description="perspective: prior std of log(focal length)")
    robust: Literal["none", "huber", "cauchy"] = Field(_FIT.robust, description="robust loss of the fit's residuals: none (paper), huber or cauchy")
    robust_scale_px: float = Field(_FIT.robust_scale_px, gt=0, description="residual beyond which the robust loss discounts (px)")
    sigma_img_px: float = Field(_FIT.sigma_img_px, gt=0, description="expected click error (px): weighs the fit's priors")
    sigma_rot_deg: float = Field(_FIT.sigma_rot_deg, gt=0, description="prior std of the rotation about the closed-form start (deg)")
    sigma_log_scale: float = Field(_FIT.sigma_log_scale, gt=0, description="prior std of log(scale) about the start")
    sigma_t_px: float = Field(_FIT.sigma_t_px, gt=0, description="prior std of the image translation about the start (px)")
    max_iter: int = Field(_FIT.max_iter, ge=0, le=1000, description="Lowe/Gauss-Newton iterations at most")
    mirror_start: bool = Field(_FIT.mirror_start, description="also fit from the depth-flipped start, keep the better")
    index: Literal["auto", "on", "off"] = Field(_IX.mode, description="coarse index for large libraries: auto (from index_min_frames on), on, off (fit every frame)")
    index_min_frames: int = Field(_IX.min_frames, ge=0, description="auto: libraries with at least this many frames use the index")
    index_candidates: int = Field(_IX.candidates, ge=1, le=100000, description="frames the index proposes per clicked frame and label reading")
    index_views: int = Field(_IX.views, ge=8, le=2000, description="virtual viewing directions of the index")
    index_cache: bool = Field(True, description="keep the index beside the teaching set as <set>.index.npz")
    viterbi_jump_px: float = Field(_VT.jump_px, ge=0, description="viterbi: cost per teaching frame off the expected advance (px)")
    viterbi_slack_frames: float = Field(_VT.slack_frames, ge=0, description="viterbi: deviation from the expected advance that costs nothing (teaching frames)")
    viterbi_speed_tolerance: float = Field(_VT.speed_tolerance, ge=0, description="viterbi: further free deviation, fraction of the expected advance")

    @model_validator(mode="before")
    @classmethod
    def _apply_preset(cls, data):
        """Fill the keys the chosen preset decides, unless they were given."""
        if isinstance(data, dict) and data.get("preset") in _PRESETS:
            return {**_PRESETS[data["preset"]], **data}
        return data

    def fit_options(self) -> FitOptions:
        """The viewpoint-fit options this table sets."""
        keys = ("camera", "focal_prior_px", "sigma_log_focal", "robust", "robust_scale_px", "sigma_img_px",
                "sigma_rot_deg", "sigma_log_scale", "sigma_t_px", "max_iter", "mirror_start")
        return FitOptions(**{k: getattr(self, k) for k in keys})

    def settings(self) -> MatchSettings:
        """The :class:`MatchSettings` this table sets."""
        return MatchSettings(
            parts=self.parts, residual=self.residual, tangential_weight=self.tangential_weight, score=self.score,
            smoothing=self.smoothing, swap=self.swap, swap_penalty_px=self.swap_penalty_px, fit=self.fit_options(),
            index=IndexOptions(self.index, self.index_min_frames, self.index_candidates, self.index_views),
            viterbi=ViterbiOptions(self.viterbi_jump_px, self.viterbi_slack_frames, self.viterbi_speed_tolerance))

"""The ``[match]`` config table, with its ``[match.fit]``, ``[match.index]`` and ``[match.viterbi]`` sub-tables: the
one home of every matching default. The library takes these objects as they are (``fit_viewpoint(..., fit)``,
``match_clicks(..., conf)``); there is no second copy of a default.

``preset = "paper"`` fills every key the preset decides (:data:`PRESET_KEYS`) that is not set explicitly with the
paper's value: 4 parts, the point-to-line residual, plain least squares (``fit.loss = "linear"``), the weak-
perspective Lowe fit of at most 50 iterations, ``e_n``, 3-tap ``e_w``, every teaching frame (no index), no swaps.
The paper's symbols (``e_n``, ``e_w``) are named only here and in the score it defines. The default was chosen by
``benchmarks/match_accuracy.py``.

Keys of earlier versions (a flat table: ``robust``, ``robust_scale_px``, ``camera``, ``max_iter``, ``index =
"auto"``, ``index_candidates``, ``viterbi_jump_px``, ...) are still read, into the sub-tables (:data:`LEGACY_KEYS`).
"""

from __future__ import annotations

import math
from typing import ClassVar, Literal

from pydantic import Field, model_validator

from base.config import StageConfig
from base.losses import Loss

CAMERAS = ("weak", "perspective", "auto")
RESIDUALS = ("line", "point", "normal_tangential")
SCORES = ("e_n", "rss")
SMOOTHING = ("none", "3tap", "viterbi", "auto")
INDEX_MODES = ("auto", "on", "off")


class FitConfig(StageConfig):
    """The viewpoint fit (Lowe's stabilised Gauss-Newton, :mod:`match.viewpoint`): camera model, priors, loss."""

    camera: Literal["weak", "perspective", "auto"] = Field("weak", description="weak: scaled orthographic (6 DOF); "
                                                                               "perspective: + focal length with "
                                                                               "a prior; auto: perspective when the "
                                                                               "annotation gives focal_px or the "
                                                                               "clicks span perspective_share of "
                                                                               "the image, else weak")
    perspective_share: float = Field(0.5, gt=0, le=2, allow_inf_nan=False, description="camera = auto: clicks "
                                                                                     "spanning this share of the "
                                                                                     "image height (or width) mean "
                                                                                     "a near camera: perspective")
    sigma_log_focal_given: float = Field(0.05, gt=0, allow_inf_nan=False, description="camera = auto with the "
                                                                                      "annotation's focal_px: prior "
                                                                                      "std of log(focal length) "
                                                                                      "about it")
    sigma_img_px: float = Field(2.0, gt=0, allow_inf_nan=False, description="expected click error (px): the unit "
                                                                            "every prior is weighed against")
    sigma_rot_deg: float = Field(30.0, gt=0, allow_inf_nan=False, description="prior std of the rotation about the "
                                                                              "closed-form start (deg)")
    sigma_log_scale: float = Field(0.3, gt=0, allow_inf_nan=False, description="prior std of log(scale) about the "
                                                                               "start (~ x/÷ 1.35)")
    sigma_t_px: float = Field(50.0, gt=0, allow_inf_nan=False, description="prior std of the image translation "
                                                                           "about the start (px)")
    focal_prior_px: float = Field(20000.0, gt=0, allow_inf_nan=False, description="perspective: prior mean of the "
                                                                                  "focal length (px; broadcast "
                                                                                  "telephoto)")
    sigma_log_focal: float = Field(1.0, gt=0, allow_inf_nan=False, description="perspective: prior std of log(focal "
                                                                               "length) (~ x/÷ 2.7)")
    loss: Loss = Field("huber", description="robust loss of the fit's residual rows: linear (plain least squares, "
                                            "paper), huber, soft_l1 or cauchy")
    loss_scale_px: float = Field(10.0, gt=0, allow_inf_nan=False, description="residual where the robust loss "
                                                                              "starts to discount (px)")
    max_iter: int = Field(15, ge=0, le=1000, description="Gauss-Newton iterations at most (early stop once every "
                                                         "frame converged)")
    ftol: float = Field(1e-6, gt=0, lt=1, description="a frame has converged when an accepted step lowers its cost "
                                                      "by less than this fraction")
    lambda0: float = Field(1.0, gt=0, allow_inf_nan=False, description="initial Levenberg-Marquardt damping of the "
                                                                       "prior W^T W")
    lambda_min: float = Field(1e-12, gt=0, allow_inf_nan=False, description="floor of the damping, so that 10 x "
                                                                            "lambda can always grow again")
    lambda_max: float = Field(1e8, gt=0, allow_inf_nan=False, description="a frame whose damping exceeds this is "
                                                                          "stuck: no step lowers its cost")
    min_scale_px_per_m: float = Field(1.0, gt=0, allow_inf_nan=False, description="a fitted scale below this is "
                                                                                  "implausible (px/m; a body < 2 px "
                                                                                  "tall)")
    max_scale_px_per_m: float = Field(1e5, gt=0, allow_inf_nan=False, description="a fitted scale above this is "
                                                                                  "implausible (px/m; a body > 100k "
                                                                                  "px tall)")
    mirror_start: bool = Field(True, description="also fit from the depth-flipped start, keep the lower final cost")

    @model_validator(mode="after")
    def _scale_bounds(self):
        if not self.min_scale_px_per_m < self.max_scale_px_per_m:
            raise ValueError("need min_scale_px_per_m < max_scale_px_per_m, got "
                             f"{self.min_scale_px_per_m}, {self.max_scale_px_per_m}")
        return self

    @property
    def n_params(self) -> int:
        """6 (weak perspective) or 7 (perspective; ``auto`` is resolved per frame before fitting)."""
        return 6 if self.camera == "weak" else 7

    @property
    def prior_weights(self):
        """``(Q,)`` diagonal of W = sigma_img / sigma_j, in px per parameter unit."""
        import numpy as np

        sig = [math.radians(self.sigma_rot_deg)] * 3 + [self.sigma_log_scale] + [self.sigma_t_px] * 2
        sig += [self.sigma_log_focal] if self.camera == "perspective" else []
        return self.sigma_img_px / np.array(sig)


class IndexConfig(StageConfig):
    """Which rows the full fit sees: every row, or a shortlist (:mod:`match.shortlist`: the cascade of cheap exact
    fits of every row; :mod:`match.index`: the older similarity index of virtual views)."""

    mode: Literal["auto", "on", "off"] = Field("auto", description="auto: a shortlist from min_frames rows on; on; "
                                                                   "off: fit every teaching frame")
    kind: Literal["cascade", "similarity"] = Field("cascade", description="cascade: cheap closed-form fits of every "
                                                                          "row, the best go to the full fit "
                                                                          "(its recall is measured in "
                                                                          "docs/matching.md); similarity: the "
                                                                          "virtual-view index (misses the exact "
                                                                          "choice in 10-25 % of queries)")
    min_frames: int = Field(100, ge=0, description="auto: libraries with at least this many frames use the "
                                                   "shortlist (below, every row is fitted; the cascade is faster "
                                                   "from ~50 rows, docs/matching.md)")
    candidates: int = Field(32, ge=1, le=100000, description="cascade: (row, label reading) pairs proposed per "
                                                             "clicked frame; similarity: rows per reading")
    prefilter: int = Field(1000, ge=1, description="cascade: with more (row, label reading) pairs than this, an "
                                                   "affine fit of every row first keeps this many for the robust "
                                                   "stage")
    views: int = Field(64, ge=8, le=2000, description="similarity: virtual viewing directions, evenly spread over "
                                                      "the sphere")
    cache: bool = Field(True, description="similarity: keep the index in $XDG_CACHE_HOME/mitori/index (else "
                                          "~/.cache/mitori/index), keyed by the set's content; nothing is written "
                                          "beside the set (the cascade needs no cache)")

    def use(self, n_frames: int) -> bool:
        """Whether a library of ``n_frames`` is searched through a shortlist."""
        return self.mode == "on" or (self.mode == "auto" and n_frames >= self.min_frames)


class ViterbiConfig(StageConfig):
    """The clip path's transition cost (:mod:`match.clip`).

    Measured on clips of 3-12 frames 1-4 apart (same tempo, another performer, and one 0.8-1.25x as fast): a slack
    of a whole frame lets the path drift a library row per step for free where the scores cannot place it.
    """

    jump_px: float = Field(4.0, ge=0, allow_inf_nan=False, description="cost per teaching frame off the expected "
                                                                       "advance (px)")
    slack_frames: float = Field(0.5, ge=0, allow_inf_nan=False, description="deviation from the expected advance "
                                                                            "that costs nothing (teaching frames)")
    speed_tolerance: float = Field(0.1, ge=0, allow_inf_nan=False, description="further free deviation, fraction of "
                                                                               "the expected advance")


#: The keys a preset decides (dotted for the sub-tables), and each preset's values for them.
PRESET_KEYS = ("parts", "residual", "score", "smoothing", "swap", "rerank", "fit.loss", "fit.camera",
               "fit.max_iter", "index.mode")
PRESETS: dict[str, dict] = {
    "default": {"parts": 8, "residual": "point", "score": "rss", "smoothing": "auto", "swap": True, "rerank": 0,
                "fit.loss": "huber", "fit.camera": "auto", "fit.max_iter": 15, "index.mode": "auto"},
    # The paper, exactly (at most 50 Lowe iterations; ours stops at 15, which changed no choice in the benchmark).
    "paper": {"parts": 4, "residual": "line", "score": "e_n", "smoothing": "3tap", "swap": False, "rerank": 0,
              "fit.loss": "linear", "fit.camera": "weak", "fit.max_iter": 50, "index.mode": "off"},
}

#: Flat keys of earlier versions -> their dotted place now (values mapped by :func:`_legacy_value`).
LEGACY_KEYS = {
    "robust": "fit.loss", "robust_scale_px": "fit.loss_scale_px", "camera": "fit.camera",
    "focal_prior_px": "fit.focal_prior_px", "sigma_log_focal": "fit.sigma_log_focal",
    "sigma_img_px": "fit.sigma_img_px", "sigma_rot_deg": "fit.sigma_rot_deg", "sigma_log_scale": "fit.sigma_log_scale",
    "sigma_t_px": "fit.sigma_t_px", "max_iter": "fit.max_iter", "mirror_start": "fit.mirror_start",
    "index_min_frames": "index.min_frames", "index_candidates": "index.candidates", "index_views": "index.views",
    "index_cache": "index.cache", "viterbi_jump_px": "viterbi.jump_px",
    "viterbi_slack_frames": "viterbi.slack_frames", "viterbi_speed_tolerance": "viterbi.speed_tolerance",
}


def _legacy_value(key: str, value):
    return "linear" if key == "robust" and value == "none" else value


def _upgrade(data: dict) -> dict:
    """Move the flat keys of earlier versions into the sub-tables (``index = "auto"`` -> ``index.mode``)."""
    data = dict(data)
    if isinstance(data.get("index"), str):
        data["index"] = {"mode": data["index"]}
    for old, new in LEGACY_KEYS.items():
        if old in data:
            table, key = new.split(".")
            sub = data.get(table, {})
            if isinstance(sub, dict):
                data[table] = {key: _legacy_value(old, data.pop(old)), **sub}
    return data


def _fill_preset(data: dict, values: dict) -> dict:
    """``data`` with each preset key that is not given set to the preset's value (sub-tables given as objects
    are taken as they are)."""
    data = dict(data)
    for dotted, value in values.items():
        table, _, key = dotted.rpartition(".")
        if not table:
            data.setdefault(key, value)
        elif isinstance(data.get(table, {}), dict):
            data[table] = {key: value, **data.get(table, {})}
    return data


class MatchConfig(StageConfig):
    """How clicked broadcast frames are matched against the teaching set (default: ours; preset "paper")."""

    #: Shown commented out in config templates, so that the preset decides them until a user sets one.
    TEMPLATE_COMMENTED: ClassVar[tuple[str, ...]] = PRESET_KEYS

    preset: Literal["default", "paper"] = Field("default", description="default: ours (measured better); paper: the "
                                                                       "paper's method exactly (keys set explicitly "
                                                                       "still win)")
    parts: Literal[4, 8, "all"] = Field(8, description="body parts fitted: 4 (paper: upper arms, thighs), 8 (+ "
                                                       "forearms, shins) or \"all\" (+ torso sides)")
    residual: Literal["line", "point", "normal_tangential"] = Field("point", description="line: distance to the "
                                                                                         "clicked centreline "
                                                                                         "(paper); point: joint to "
                                                                                         "joint; normal_tangential: "
                                                                                         "point split across/along "
                                                                                         "the part")
    tangential_weight: float = Field(0.5, gt=0, le=1, description="normal_tangential: weight of the along-part "
                                                                  "component (0-1]")
    score: Literal["e_n", "rss"] = Field("rss", description="what ranks the teaching frames: e_n, the sum of each "
                                                            "part's RMS residual (paper); rss, the root of the "
                                                            "fit's own objective (px)")
    smoothing: Literal["none", "3tap", "viterbi", "auto"] = Field("3tap", description="3tap: mean score of "
                                                                                      "neighbouring teaching frames "
                                                                                      "(paper); viterbi: a clip's "
                                                                                      "frames jointly; auto: viterbi "
                                                                                      "for frames sharing a clip id, "
                                                                                      "else 3tap; none")
    swap: bool = Field(True, description="also score the left/right-swapped labels and keep the better reading")
    swap_penalty_px: float = Field(2.0, ge=0, description="added to the swapped reading's score (px): prefers the "
                                                          "labels as given where both readings explain the clicks "
                                                          "alike")
    rerank: int = Field(0, ge=0, le=1000, description="re-rank this many best rows (and their neighbours) with "
                                                      "per-segment length scales that absorb another "
                                                      "performer's proportions; 0: off (measured no better at "
                                                      "5 px; viterbi clips: off)")
    rerank_sigma_log_length: float = Field(0.08, gt=0, allow_inf_nan=False, description="re-ranking: prior std "
                                                                                        "of log(segment length "
                                                                                        "scale) (~ x/÷ 1.08)")
    fit: FitConfig = Field(default_factory=FitConfig, description="the viewpoint fit: camera model, priors, robust "
                                                                  "loss, iterations")
    index: IndexConfig = Field(default_factory=IndexConfig, description="the shortlist of rows the full "
                                                                              "fit sees (cascade or index)")
    viterbi: ViterbiConfig = Field(default_factory=ViterbiConfig, description="smoothing = viterbi: the clip path's "
                                                                              "transition cost")

    @model_validator(mode="before")
    @classmethod
    def _apply_preset(cls, data):
        """Read the keys of earlier versions, then fill the keys the chosen preset decides, unless given."""
        if not isinstance(data, dict):
            return data
        data = _upgrade(data)
        preset = data.get("preset", "default")
        return _fill_preset(data, PRESETS[preset]) if preset in PRESETS else data


def applied_smoothing(conf: MatchConfig, clip: str = "", n_frames: int = 1) -> MatchConfig:
    """``conf`` with ``smoothing = "auto"`` resolved: ``viterbi`` for ``n_frames >= 2`` frames sharing a clip id
    ``clip`` (not ""), else ``3tap``; other settings returned as they are."""
    if conf.smoothing != "auto":
        return conf
    return conf.model_copy(update={"smoothing": "viterbi" if clip and n_frames >= 2 else "3tap"})


def with_preset(conf: MatchConfig, preset: str) -> MatchConfig:
    """``conf`` with ``preset`` deciding every preset key (:data:`PRESET_KEYS`); other keys kept."""
    data = conf._as_given()
    for dotted in PRESET_KEYS:
        table, _, key = dotted.rpartition(".")
        (data[table] if table else data).pop(key)
    return MatchConfig.model_validate({**data, "preset": preset})


#: Ours (measured better) and the paper's method.
DEFAULT = MatchConfig()
PAPER = MatchConfig(preset="paper")

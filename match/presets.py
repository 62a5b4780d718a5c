"""How a match is scored: :class:`MatchSettings`, with the paper's method (:data:`PAPER`) and ours (:data:`DEFAULT`).

The default was chosen by ``benchmarks/match_accuracy.py`` (held-out frames of several synthetic motions,
random broadcast cameras, a differently proportioned performer, 5 px clicks, missing clicks and swaps); run it
for the table.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from base.joints import parts_for
from match.residuals import RESIDUALS
from match.viewpoint import FitOptions

SMOOTHING = ("none", "3tap", "viterbi")
#: What ranks the teaching frames: the paper's ``e_n = sum_k e'_k`` or the root of the fit's own objective.
SCORES = ("e_n", "rss")
INDEX_MODES = ("auto", "on", "off")


@dataclass(frozen=True)
class ViterbiOptions:
    """The clip path's transition cost (see :mod:`match.clip`)."""

    # Measured on clips of 3-12 frames 1-4 apart (same tempo, another performer, and one 0.8-1.25x as fast): a
    # slack of a whole frame lets the path drift a library row per step for free where the scores cannot place it.
    jump_px: float = 4.0             # cost per teaching frame of deviation from the expected advance, px
    slack_frames: float = 0.5        # deviation that costs nothing, teaching frames
    speed_tolerance: float = 0.1     # further free deviation, as a fraction of the expected advance

    def __post_init__(self):
        if not (self.jump_px >= 0 and self.slack_frames >= 0 and self.speed_tolerance >= 0):
            raise ValueError(f"ViterbiOptions must be non-negative, got {self}")


@dataclass(frozen=True)
class IndexOptions:
    """The coarse index (see :mod:`match.index`)."""

    mode: str = "auto"               # "auto": use it from min_frames on; "on"; "off": fit every frame
    min_frames: int = 400            # libraries with at least this many frames use the index in "auto" mode
    candidates: int = 32             # library frames the index proposes per clicked frame and label reading
    views: int = 64                  # virtual viewing directions, evenly spread over the sphere

    def __post_init__(self):
        if self.mode not in INDEX_MODES:
            raise ValueError(f"index mode must be one of {INDEX_MODES}, got {self.mode!r}")
        if self.min_frames < 0 or self.candidates < 1 or self.views < 1:
            raise ValueError(f"IndexOptions: min_frames >= 0, candidates >= 1, views >= 1, got {self}")

    def use(self, n_frames: int) -> bool:
        """Whether a library of ``n_frames`` is searched through the index."""
        return self.mode == "on" or (self.mode == "auto" and n_frames >= self.min_frames)


@dataclass(frozen=True)
class MatchSettings:
    """Everything that decides a match.

    Attributes:
        parts: ``4`` (paper), ``8`` or ``"all"`` (8 + the torso's sides); a part counts when both joints are clicked.
        residual: ``"line"`` (paper), ``"point"`` or ``"normal_tangential"`` (see :mod:`match.residuals`).
        tangential_weight: along-part weight of ``normal_tangential``, (0, 1].
        score: ``"e_n"`` (paper: the sum over parts of each part's RMS residual, px) or ``"rss"`` (the square root
            of the objective the viewpoint fit minimised, robust loss and priors included, px: the negative
            log-likelihood the fit maximised, so frames are ranked by the same measure they were fitted by).
        smoothing: ``"none"``, ``"3tap"`` (paper) or ``"viterbi"`` (a clip's frames jointly).
        swap: also score the left/right-swapped reading of the clicks and keep the better per teaching frame.
        swap_penalty_px: added to the swapped reading's score, px: prefers the labels as given where both readings
            explain the clicks alike (a left/right-symmetric pose seen from either side), which otherwise
            puts the fitted camera on the wrong side of the body about half the time.
        fit: the viewpoint fit (camera model, priors, robust loss).
        index: the coarse index for large libraries.
        viterbi: the clip path's transition cost.
    """

    parts: int | str = 8
    residual: str = "point"
    tangential_weight: float = 0.5
    score: str = "rss"
    smoothing: str = "3tap"
    swap: bool = True
    swap_penalty_px: float = 2.0
    fit: FitOptions = field(default_factory=lambda: FitOptions(robust="huber", max_iter=15))
    index: IndexOptions = field(default_factory=IndexOptions)
    viterbi: ViterbiOptions = field(default_factory=ViterbiOptions)

    def __post_init__(self):
        parts_for(self.parts)
        if self.residual not in RESIDUALS:
            raise ValueError(f"residual must be one of {RESIDUALS}, got {self.residual!r}")
        if self.score not in SCORES:
            raise ValueError(f"score must be one of {SCORES}, got {self.score!r}")
        if self.smoothing not in SMOOTHING:
            raise ValueError(f"smoothing must be one of {SMOOTHING}, got {self.smoothing!r}")
        if not (0 < self.tangential_weight <= 1) or self.swap_penalty_px < 0:
            raise ValueError("tangential_weight must be in (0, 1] and swap_penalty_px >= 0")

    def with_(self, **changes) -> "MatchSettings":
        """A copy with ``changes``; keys of :class:`FitOptions` go to ``fit``."""
        fit_keys = {k: changes.pop(k) for k in list(changes) if k in FitOptions.__dataclass_fields__}
        return replace(self, **changes, fit=replace(self.fit, **fit_keys)) if fit_keys else replace(self, **changes)


#: The paper, exactly (50 Lowe iterations at most; ours stops at 15, which changed no choice in the benchmark): 4 parts, the point-to-line residual, plain least squares, a weak-perspective Lowe fit from
#: the closed-form start and its mirror, e_n, 3-tap e_w, argmin over every teaching frame; no swaps, no index.
PAPER = MatchSettings(parts=4, residual="line", score="e_n", smoothing="3tap", swap=False, fit=FitOptions(),
                      index=IndexOptions(mode="off"))
#: Ours (measured better; see the module docstring).
DEFAULT = MatchSettings()
PRESETS = {"default": DEFAULT, "paper": PAPER}

"""The ``[teach]`` config table (and its ``[teach.checks]`` thresholds)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from base.config import StageConfig


class ValidateConfig(StageConfig):
    """Thresholds of the content checks of ``mitori teach validate`` (:mod:`teaching.validate`)."""

    max_missing_share: float = Field(0.2, ge=0.0, le=1.0, description="a needed joint may be missing (NaN) in at "
                                                                      "most this share of a motion's frames")
    bone_tolerance: float = Field(0.2, gt=0.0, description="a bone off its median length by more than this fraction "
                                                           "is inconsistent in that frame")
    bone_floor_mm: float = Field(25.0, ge=0.0, description="deviations up to this many mm never count, whatever the "
                                                           "fraction (short bones, such as the face's)")
    max_bad_bone_share: float = Field(0.05, ge=0.0, le=1.0, description="a bone may be inconsistent in at most this "
                                                                        "share of frames (more: mislabelled joints)")
    max_flipped_share: float = Field(0.0, ge=0.0, le=1.0, description="share of frames whose hip axis may point "
                                                                      "against the shoulder axis (> 90 degrees "
                                                                      "apart: left/right swapped legs or arms)")
    max_label_swaps: int = Field(0, ge=0, description="left/right label swaps a motion may show (a joint pair that "
                                                      "continues as its twin from one frame to the next)")
    max_joint_speed_m_s: float = Field(25.0, gt=0.0, description="99th percentile joint speed above which the "
                                                                 "frame rate (or the units) is implausible (m/s)")
    min_fps: float = Field(10.0, gt=0.0, description="lowest plausible frame rate of a motion capture (frames per "
                                                     "second)")
    max_fps: float = Field(2000.0, gt=0.0, description="highest plausible frame rate (frames per second)")
    max_jitter_mm: float = Field(20.0, gt=0.0, description="median frame-to-frame second difference of the limb "
                                                           "joints above which a motion is too noisy (mm; 10 m/s^2 "
                                                           "at 60 fps is 2.8 mm)")


class TeachConfig(StageConfig):
    """How motions become a teaching set."""

    dedup_threshold_mm: float = Field(
        10.0, ge=0.0, description="drop a frame when every body part moved less than this from the last kept frame "
                                  "(mm); 0 keeps all")
    dedup_parts: Literal[4, 8] = Field(8, description="body parts compared by duplicate removal: 4 (upper arms, "
                                                      "thighs) or 8 (+ forearms, shins)")
    checks: ValidateConfig = Field(default_factory=ValidateConfig, description="thresholds of the content checks "
                                                                               "of teach validate")

"""The ``[teach]`` config table."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from base.config import StageConfig


class TeachConfig(StageConfig):
    """How motions become a teaching set."""

    dedup_threshold_mm: float = Field(
        10.0, ge=0.0, description="drop a frame when every body part moved less than this from the last kept frame "
                                  "(mm); 0 keeps all")
    dedup_parts: Literal[4, 8] = Field(8, description="body parts compared by duplicate removal: 4 (upper arms, "
                                                      "thighs) or 8 (+ forearms, shins)")

"""The ``[demo]`` config table: the synthetic capture that ``mitori demo`` runs the pipeline on."""

from __future__ import annotations

from pydantic import Field

from base.config import StageConfig


class DemoConfig(StageConfig):
    """The synthetic scene: rig, noise, and the broadcast query."""

    seed: int = Field(0, ge=0, description="seed of every random draw in the scene")
    noise_px: float = Field(1.0, ge=0.0, description="Gaussian noise of the rig's 2D tracks (px)")
    dropout: float = Field(0.02, ge=0.0, lt=1.0, description="share of 2D observations missing")
    outlier_rate: float = Field(0.01, ge=0.0, lt=1.0, description="share of 2D observations replaced by gross outliers")
    board_views: int = Field(60, ge=10, le=1000, description="ChArUco board poses rendered for every rig camera")
    click_noise_px: float = Field(2.0, ge=0.0, description="Gaussian noise of the broadcast clicks (px)")

"""The ``[triangulate]`` config table."""

from __future__ import annotations

from pydantic import Field

from capture.settings import StageConfig


class TriangulateConfig(StageConfig):
    """How 2D tracks become 3D joints."""

    min_cameras: int = Field(2, ge=2, description="fewest cameras that must see a joint to triangulate it")
    min_score: float = Field(0.0, ge=0.0, le=1.0, description="observations with a lower confidence are ignored")

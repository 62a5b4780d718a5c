"""The base of every stage's config schema (pydantic): strict types, unknown keys rejected, immutable.

Each stage declares its config table as a subclass in its own ``config`` module; that class is the only place
the stage's defaults live. Field descriptions are the one-line comments shown in ``mitori init`` configs.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict


class StageConfig(BaseModel):
    """A config table: every field has a default, a type, a range where it makes sense, and a description."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, validate_default=True)

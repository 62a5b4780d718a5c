"""Stage 3 — teaching: teaching sets of 3D motions in HDF5."""

from teaching.library import Library
from teaching.teaching_set import SCHEMA_VERSION, TeachingSet

__all__ = ["Library", "SCHEMA_VERSION", "TeachingSet"]

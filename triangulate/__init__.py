"""Stage 2 — triangulate: 2D tracks and cameras -> 3D joint trajectories."""

from triangulate.dlt import reprojection_error, triangulate
from triangulate.motion import Motion3D
from triangulate.tracks import triangulate_tracks

__all__ = ["Motion3D", "reprojection_error", "triangulate", "triangulate_tracks"]

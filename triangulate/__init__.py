"""Stage 2 — triangulate: 2D tracks and cameras -> 3D joint trajectories."""

from triangulate.dlt import Triangulation, reprojection_error, triangulate, triangulate_points
from triangulate.filters import butterworth, fill_gaps, savitzky_golay
from triangulate.motion import Motion3D
from triangulate.refine import RefineOptions, refine_clip
from triangulate.robust import triangulate_robust
from triangulate.tracks import triangulate_tracks

__all__ = [
    "Motion3D", "RefineOptions", "Triangulation", "butterworth", "fill_gaps", "refine_clip", "reprojection_error",
    "savitzky_golay", "triangulate", "triangulate_points", "triangulate_robust", "triangulate_tracks",
]

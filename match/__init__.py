"""Stage 4 — match: clicked joints in one broadcast frame + a teaching set -> the best teaching pose and camera.

Imports only earlier stages (capture, triangulate, teaching).
"""

from match.matcher import PAPER_PRESET, SMOOTHING, ambiguity, match_clicks, smooth_scores
from match.residuals import RESIDUALS, Targets, build_targets, hesse_line, line_distances
from match.result import Clicks, MatchResult, WeakPerspectiveCamera
from match.viewpoint import FitOptions, ViewpointFit, closed_form_start, fit_viewpoint, mirror_rotation

__all__ = [
    "PAPER_PRESET", "SMOOTHING", "RESIDUALS", "ambiguity", "match_clicks", "smooth_scores",
    "Targets", "build_targets", "hesse_line", "line_distances",
    "Clicks", "MatchResult", "WeakPerspectiveCamera",
    "FitOptions", "ViewpointFit", "closed_form_start", "fit_viewpoint", "mirror_rotation",
]

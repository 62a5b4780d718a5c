"""Stage 4 — match: clicked joints in broadcast frames + a teaching set -> the best teaching pose and camera.

Imports only earlier stages (capture, triangulate, teaching).
"""

from match.cameras import PerspectiveCamera, WeakPerspectiveCamera
from match.matcher import FrameScores, ambiguity, match_clicks, score_frames, smooth_scores
from match.presets import DEFAULT, PAPER, PRESETS, IndexOptions, MatchSettings, ViterbiOptions
from match.residuals import PARTS_ALL, RESIDUALS, Targets, build_targets, hesse_line, line_distances, parts_for
from match.result import Clicks, MatchResult, RunnerUp
from match.viewpoint import FitOptions, ViewpointFit, closed_form_start, fit_viewpoint, mirror_rotation

__all__ = [
    "DEFAULT", "PAPER", "PRESETS", "PARTS_ALL", "RESIDUALS",
    "Clicks", "FitOptions", "FrameScores", "IndexOptions", "MatchResult", "MatchSettings", "PerspectiveCamera",
    "RunnerUp", "Targets", "ViewpointFit", "ViterbiOptions", "WeakPerspectiveCamera",
    "ambiguity", "build_targets", "closed_form_start", "fit_viewpoint", "hesse_line", "line_distances",
    "match_clicks", "mirror_rotation", "parts_for", "score_frames", "smooth_scores",
]

"""Stage 4 — match: clicked joints in broadcast frames + a teaching set -> the best teaching pose and camera.

Imports only earlier stages (base, capture, triangulate, teaching). Names load on first use.
"""

from base.lazy import lazy_exports

_EXPORTS = {
    "PerspectiveCamera": "match.cameras", "WeakPerspectiveCamera": "match.cameras",
    "FrameScores": "match.matcher", "ambiguity": "match.matcher", "match_clicks": "match.matcher",
    "score_frames": "match.matcher", "smooth_scores": "match.matcher",
    "DEFAULT": "match.config", "PAPER": "match.config", "PRESETS": "match.config", "with_preset": "match.config",
    "MatchConfig": "match.config", "FitConfig": "match.config", "IndexConfig": "match.config",
    "ViterbiConfig": "match.config",
    "PARTS_ALL": "base.joints", "parts_for": "base.joints",
    "RESIDUALS": "match.residuals", "Targets": "match.residuals", "build_targets": "match.residuals",
    "hesse_line": "match.residuals", "line_distances": "match.residuals",
    "Clicks": "match.result", "MatchResult": "match.result", "RunnerUp": "match.result",
    "ViewpointFit": "match.viewpoint", "closed_form_start": "match.viewpoint",
    "fit_viewpoint": "match.viewpoint", "mirror_rotation": "match.viewpoint",
    "match_clip": "match.clip", "match_annotations": "match.run",
    "load_annotations": "match.annotations",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

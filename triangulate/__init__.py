"""Stage 2 — triangulate: 2D tracks and cameras -> 3D joint trajectories; motion files.

Names load on first use: ``import triangulate.config`` imports neither scipy nor h5py.
"""

from base.lazy import lazy_exports

_EXPORTS = {
    "Triangulation": "triangulate.dlt", "triangulate_points": "triangulate.planar_quality",
    "triangulate": "triangulate.points", "reprojection_error": "triangulate.points",
    "triangulate_robust": "triangulate.planar_quality", "choose_people": "triangulate.people",
    "butterworth": "triangulate.filters", "fill_gaps": "triangulate.filters", "savitzky_golay": "triangulate.filters",
    "Motion3D": "triangulate.motion", "refine_clip": "triangulate.refine",
    "triangulate_tracks": "triangulate.reconstruct", "TriangulateConfig": "triangulate.config",
    "SyncConfig": "triangulate.config", "sync_tracks": "triangulate.sync", "load_offsets": "triangulate.offsets",
    "save_offsets": "triangulate.offsets", "apply_offsets": "triangulate.offsets",
    "read_motion": "triangulate.formats", "write_motion": "triangulate.formats",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

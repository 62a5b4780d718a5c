"""Stage 3 — teaching: teaching sets of 3D motions in HDF5. Names load on first use (h5py only then)."""

from base.lazy import lazy_exports

_EXPORTS = {
    "Library": "teaching.library", "SCHEMA_VERSION": "teaching.teaching_set", "TeachingSet": "teaching.teaching_set",
    "StoredMotion": "teaching.teaching_set", "TeachConfig": "teaching.config",
    "remove_duplicates": "teaching.dedup", "body_axes": "teaching.dedup", "map_joints": "teaching.names",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

"""Stage 1 — capture: cameras, calibration files, 2D joint tracks and the joint vocabulary."""

from capture.camera import CameraGroup
from capture.errors import ConfigError, InputError, MitoriError, ShapeError
from capture.keypoints import LAYOUTS, KeypointLayout, canonical_name, get_layout, read_tracks
from capture.skeleton import COCO17, LIMB_JOINTS, PARTS_4, PARTS_8, LimbPart, Skeleton
from capture.tracks import Tracks2D

__all__ = [
    "CameraGroup", "ConfigError", "InputError", "MitoriError", "ShapeError",
    "COCO17", "LIMB_JOINTS", "PARTS_4", "PARTS_8", "LimbPart", "Skeleton", "Tracks2D",
    "LAYOUTS", "KeypointLayout", "canonical_name", "get_layout", "read_tracks",
]

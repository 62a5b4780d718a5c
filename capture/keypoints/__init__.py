"""2D keypoint readers: detector outputs (OpenPose, COCO-style, DeepLabCut, plain CSV/NPZ) -> ``Tracks2D``.

:func:`read_tracks` is the front door: one source per camera, formats detected from the path.
"""

from capture.keypoints.coco import read_coco
from capture.keypoints.deeplabcut import read_deeplabcut
from capture.keypoints.detections import Detections
from capture.keypoints.layouts import (
    BODY_25, BODY_25B, CANONICAL_ORDER, COCO_17, COCO_18, HALPE_26, LAYOUTS, KeypointLayout, canonical_name,
    get_layout,
)
from capture.keypoints.openpose import read_openpose
from capture.keypoints.people import choose_people
from capture.keypoints.plain import read_plain_csv, read_plain_npz
from capture.keypoints.tracks import detect_format, read_detections, read_tracks, tracks_from_detections

__all__ = [
    "BODY_25", "BODY_25B", "CANONICAL_ORDER", "COCO_17", "COCO_18", "HALPE_26", "LAYOUTS", "Detections",
    "KeypointLayout", "canonical_name", "choose_people", "detect_format", "get_layout", "read_coco",
    "read_deeplabcut", "read_detections", "read_openpose", "read_plain_csv", "read_plain_npz", "read_tracks",
    "tracks_from_detections",
]

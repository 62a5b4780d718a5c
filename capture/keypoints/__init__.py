"""2D keypoints: detector outputs (OpenPose, COCO-style, DeepLabCut, plain CSV/NPZ) and layouts -> ``Tracks2D``.

:func:`read_tracks` is the front door: one source per camera, formats detected from the path. Names load on
first use.
"""

from base.lazy import lazy_exports

_LAYOUTS = ("BLAZEPOSE_33", "BODY_25", "BODY_25B", "COCO_17", "COCO_18", "HALPE_26", "LAYOUTS", "KeypointLayout",
            "get_layout", "layout_for_size")
_EXPORTS = {
    **{name: "capture.keypoints.layouts" for name in _LAYOUTS},
    "CANONICAL_ORDER": "base.joints", "canonical_name": "base.joints",
    "Detections": "capture.keypoints.person_detections", "Tracks2D": "capture.keypoints.tracks2d",
    "load_tracks_npz": "capture.keypoints.tracks2d", "save_tracks_npz": "capture.keypoints.tracks2d",
    "read_coco": "capture.keypoints.coco", "read_deeplabcut": "capture.keypoints.deeplabcut",
    "read_openpose": "capture.keypoints.openpose", "read_plain_csv": "capture.keypoints.plain",
    "read_plain_npz": "capture.keypoints.plain", "FORMATS": "capture.keypoints.readers",
    "detect_format": "capture.keypoints.readers", "read_detections": "capture.keypoints.readers",
    "read_tracks": "capture.keypoints.readers", "tracks_from_detections": "capture.keypoints.readers",
    "most_confident": "capture.keypoints.readers",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

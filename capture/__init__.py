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

# Calibration: loaded on first use, so that `import capture` does not import OpenCV.
_LAZY = {
    "BoardDetection": "capture.boards", "Checkerboard": "capture.boards", "CharucoBoard": "capture.boards",
    "board_from_spec": "capture.boards", "CalibrateConfig": "capture.calibrate_config",
    "IntrinsicsResult": "capture.intrinsics", "calibrate_intrinsics": "capture.intrinsics",
    "detect_views": "capture.intrinsics", "RigResult": "capture.rig_calibration",
    "calibrate_rig": "capture.rig_calibration", "compare_cameras": "capture.calib_metrics",
    "camera_errors": "capture.calib_metrics", "load_opencv_yaml": "capture.opencv_yaml",
    "save_opencv_yaml": "capture.opencv_yaml", "write_rig_report": "capture.calib_report",
    "write_intrinsics_report": "capture.calib_report",
}
__all__ += list(_LAZY)


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'capture' has no attribute {name!r}")

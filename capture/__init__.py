"""Stage 1 — capture: cameras, their calibration, and 2D joint tracks.

``capture.cameras``: the camera model (:class:`CameraGroup`), lens distortion, projection and calibration files
(Anipose TOML, OpenCV YAML). ``capture.footage``: image and video files, read once for every use.
``capture.calibration``: boards, intrinsics, rig calibration with bundle adjustment, reports.
``capture.keypoints``: readers of detector outputs and layouts into :class:`Tracks2D`. ``capture.detect``: a pose
detector (BlazePose) on footage -> keypoint files. Every name below
is loaded on first use, so ``import capture`` imports neither OpenCV nor scipy.
"""

from base.lazy import lazy_exports

_EXPORTS = {
    # cameras
    "CameraGroup": "capture.cameras.group", "load_calibration": "capture.cameras.group",
    "save_calibration": "capture.cameras.anipose_toml", "load_opencv_yaml": "capture.cameras.opencv_yaml",
    "save_opencv_yaml": "capture.cameras.opencv_yaml",
    # calibration
    "BoardDetection": "capture.calibration.boards", "Checkerboard": "capture.calibration.boards",
    "CharucoBoard": "capture.calibration.boards", "board_from_spec": "capture.calibration.boards",
    "CalibrateConfig": "capture.calibration.config", "IntrinsicsResult": "capture.calibration.intrinsics",
    "calibrate_intrinsics": "capture.calibration.intrinsics", "detect_views": "capture.calibration.intrinsics",
    "RigResult": "capture.calibration.rig", "calibrate_rig": "capture.calibration.rig",
    "compare_cameras": "capture.calibration.camera_errors", "camera_errors": "capture.calibration.camera_errors",
    "write_rig_report": "capture.calibration.report", "write_intrinsics_report": "capture.calibration.report",
    # keypoints
    "Tracks2D": "capture.keypoints.tracks2d", "LAYOUTS": "capture.keypoints.layouts",
    "KeypointLayout": "capture.keypoints.layouts", "get_layout": "capture.keypoints.layouts",
    "read_tracks": "capture.keypoints.readers",
    # the base layer's vocabulary, re-exported where users have found it
    "ConfigError": "base.errors", "InputError": "base.errors", "MitoriError": "base.errors",
    "ShapeError": "base.errors", "COCO17": "base.joints", "LIMB_JOINTS": "base.joints", "PARTS_4": "base.joints",
    "PARTS_8": "base.joints", "LimbPart": "base.joints", "Skeleton": "base.joints", "canonical_name": "base.joints",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

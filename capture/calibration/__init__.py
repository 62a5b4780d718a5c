"""Calibration: boards and their detection, single-camera intrinsics, rig extrinsics by bundle adjustment,
accuracy against known cameras, reports, and the ``[calibrate]`` stage (config and run). Names load on first
use (OpenCV is imported only then)."""

from base.lazy import lazy_exports

_EXPORTS = {
    "BoardDetection": "capture.calibration.boards", "Checkerboard": "capture.calibration.boards",
    "CharucoBoard": "capture.calibration.boards", "board_from_spec": "capture.calibration.boards",
    "CalibrateConfig": "capture.calibration.config", "IntrinsicsResult": "capture.calibration.intrinsics",
    "calibrate_intrinsics": "capture.calibration.intrinsics", "detect_views": "capture.calibration.intrinsics",
    "RigResult": "capture.calibration.rig", "calibrate_rig": "capture.calibration.rig",
    "bundle_adjust": "capture.calibration.bundle_adjust", "camera_errors": "capture.calibration.camera_errors",
    "compare_cameras": "capture.calibration.camera_errors", "write_rig_report": "capture.calibration.report",
    "write_intrinsics_report": "capture.calibration.report", "save_detections": "capture.calibration.board_detections",
    "load_detections": "capture.calibration.board_detections",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

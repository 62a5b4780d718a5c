"""Cameras: the calibrated camera model (:class:`CameraGroup`), OpenCV lens distortion, projection to pixels,
and calibration files (Anipose/Pose2Sim TOML, OpenCV YAML, Qualisys .qca). Names load on first use."""

from base.lazy import lazy_exports

_EXPORTS = {
    "CameraGroup": "capture.cameras.group", "load_calibration": "capture.cameras.group",
    "load_qualisys": "capture.cameras.group",
    "save_calibration": "capture.cameras.anipose_toml", "calibration_document": "capture.cameras.anipose_toml",
    "load_opencv_yaml": "capture.cameras.opencv_yaml", "save_opencv_yaml": "capture.cameras.opencv_yaml",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

"""Footage in: video files and image folders as frames with numbers and timestamps; the one reader of image and
video files (calibration reads its board views through it too); frame-size checks against a calibration.

:func:`open_footage` opens either kind; :func:`read_image` reads one image file; :func:`match_calibration_size`
says how footage whose frames differ in size from a calibration's image is used (or refuses it). Names load on
first use (OpenCV is imported only then).
"""

from base.lazy import lazy_exports

_EXPORTS = {
    "DEFAULT_FPS": "capture.footage.footage", "Footage": "capture.footage.footage",
    "open_footage": "capture.footage.footage", "IMAGE_SUFFIXES": "capture.footage.image_files",
    "ImageFolder": "capture.footage.image_files", "natural_key": "capture.footage.image_files",
    "read_image": "capture.footage.image_files", "SizePolicy": "capture.footage.size",
    "match_calibration_size": "capture.footage.size", "VIDEO_SUFFIXES": "capture.footage.video",
    "VideoFile": "capture.footage.video", "claimed_frame_count": "capture.footage.video",
    "is_video": "capture.footage.video",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

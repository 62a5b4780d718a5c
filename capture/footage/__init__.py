"""Footage in: video files and image folders as frames with numbers and timestamps, and frame-size checks.

:func:`open_footage` opens either kind; :func:`match_calibration_size` says how footage whose frames differ in
size from a calibration's image is used (or refuses it).
"""

from capture.footage.footage import DEFAULT_FPS, Footage, open_footage
from capture.footage.images import IMAGE_SUFFIXES, natural_key
from capture.footage.size import SizePolicy, match_calibration_size
from capture.footage.video import VideoFile

__all__ = ["DEFAULT_FPS", "IMAGE_SUFFIXES", "Footage", "SizePolicy", "VideoFile", "match_calibration_size",
           "natural_key", "open_footage"]

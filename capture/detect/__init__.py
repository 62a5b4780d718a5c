"""2D pose detection on footage: backends (BlazePose shipped; your own via :class:`PoseBackend`), people over
time, left/right consistency, keypoint files and contact sheets.

:func:`detect_footage` does one video or image folder; :func:`detect_all` several, in parallel processes.
BlazePose needs the LiteRT runtime (``pip install 'mitori[detect]'``), imported only when it is made.
"""

from capture.detect.backend import People, PoseBackend
from capture.detect.batch import detect_all
from capture.detect.config import DetectConfig
from capture.detect.run import detect_footage, make_backend
from capture.detect.sides import find_swaps, fix_sides
from capture.detect.tracking import PeopleTracks, track_people

__all__ = ["DetectConfig", "People", "PeopleTracks", "PoseBackend", "detect_all", "detect_footage", "find_swaps",
           "fix_sides", "make_backend", "track_people"]

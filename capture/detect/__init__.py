"""2D pose detection on footage: backends (BlazePose shipped; your own via :class:`PoseBackend`), people over
time, left/right consistency, keypoint files and contact sheets.

:func:`detect_footage` does one video or image folder; :func:`detect_all` several, in parallel processes;
:func:`detect_image` finds the one person someone points at in one image (an annotation page).
BlazePose needs the LiteRT runtime (``pip install 'mitori[detect]'``), imported only when it is made. Names
load on first use, so ``import capture.detect`` imports neither OpenCV nor LiteRT.
"""

from base.lazy import lazy_exports

_EXPORTS = {
    "People": "capture.detect.backend", "PoseBackend": "capture.detect.backend",
    "detect_all": "capture.detect.batch", "DetectConfig": "capture.detect.config",
    "detect_footage": "capture.detect.run", "make_backend": "capture.detect.run",
    "detect_image": "capture.detect.one_image", "region_around": "capture.detect.one_image",
    "find_swaps": "capture.detect.sides", "fix_sides": "capture.detect.sides",
    "PeopleTracks": "capture.detect.tracking", "track_people": "capture.detect.tracking",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

"""The clip the page shows: a video file, an image folder or one image, frame by number, as JPEG.

Frames are read through :mod:`capture.footage` (mitori's one reader of video and image files: exact frame counts,
natural order of file names, container timestamps and where the frame rate came from, random access that decodes
the fewest frames). This module adds only what the page needs: JPEG bytes, encoded once per frame and kept in a
cache bounded in bytes, and a background thread that fills it.

Frames are BGR ``(H, W, 3)`` uint8 arrays in the original image's pixels (OpenCV convention: the centre of the
top-left pixel is (0, 0)).
"""

from __future__ import annotations

import logging
import os
import threading
from collections import OrderedDict
from pathlib import Path

import numpy as np

from base.errors import InputError
from capture.footage import IMAGE_SUFFIXES, Footage, is_video, open_footage

log = logging.getLogger(__name__)

#: JPEG quality of the frames sent to the page: visually lossless for clicking, ~4x smaller than PNG.
JPEG_QUALITY = 90
#: Bytes of encoded frames kept (a 1080p JPEG at quality 90 is ~0.2-0.5 MB, so several hundred frames).
CACHE_BYTES = 256 << 20


def _encode(image: np.ndarray) -> bytes:
    import cv2

    ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    return buf.tobytes()


class Clip:
    """The frames of one broadcast clip, read on demand and cached as JPEG (use :func:`open_clip`).

    Attributes:
        path: the video file, image folder or image.
        kind: ``"video"``, ``"folder"`` or ``"image"``.
        frame_count: number of frames (a video's counted exactly on opening).
        size_wh: ``(width, height)`` pixels.
        fps: frames per second: given, the container's, or 30 assumed (with a warning) for images.
        fps_source: ``"argument"``, ``"container"`` or ``"default"`` (assumed).
        timestamps_s: ``(frame_count,)`` each frame's time, seconds (the container's presentation times).
    """

    def __init__(self, footage: Footage, kind: str):
        self.footage, self.path, self.kind = footage, footage.path, kind
        self.frame_count, self.size_wh = footage.frame_count, tuple(footage.size_wh)
        self.fps, self.fps_source, self.timestamps_s = footage.fps, footage.fps_source, footage.timestamps_s
        self._read_lock, self._cache_lock = threading.Lock(), threading.Lock()
        self._jpegs: OrderedDict[int, bytes] = OrderedDict()
        self._cached_bytes = 0
        self._stop, self._warmer = threading.Event(), None

    def check_index(self, index: int) -> int:
        """``index`` when it names a frame; InputError otherwise."""
        if not 0 <= index < self.frame_count:
            raise InputError(f"frame {index} is outside the clip (frames 0..{self.frame_count - 1})", self.path)
        return index

    def image(self, index: int) -> np.ndarray:
        """Frame ``index`` as a read-only ``(H, W, 3)`` BGR uint8 array."""
        self.check_index(index)
        with self._read_lock:
            return self.footage.read(index)

    def jpeg(self, index: int) -> bytes:
        """Frame ``index`` as JPEG bytes, encoded once and cached (LRU, :data:`CACHE_BYTES`)."""
        return self._cached(index) or self._keep(index, _encode(self.image(index)))

    def _cached(self, index: int) -> bytes | None:
        with self._cache_lock:
            data = self._jpegs.get(index)
            if data is not None:
                self._jpegs.move_to_end(index)
            return data

    def _keep(self, index: int, data: bytes) -> bytes:
        with self._cache_lock:
            if index not in self._jpegs:
                self._jpegs[index] = data
                self._cached_bytes += len(data)
            while self._cached_bytes > CACHE_BYTES and len(self._jpegs) > 1:
                self._cached_bytes -= len(self._jpegs.popitem(last=False)[1])
        return data

    def warm(self, limit_bytes: int = CACHE_BYTES // 2) -> threading.Thread:
        """Encode frames 0, 1, 2, ... into the cache on a background thread, until the cache holds ``limit_bytes``
        or the clip ends; a frame that cannot be read stops it. The thread reads through a reader of its own
        (:meth:`~capture.footage.Footage.twin`), so its sequential pass never moves the decoder the page's
        requests read with (a video seeks only where the user jumps)."""
        reader = self.footage.twin()

        def run():
            try:
                for i in range(self.frame_count):
                    if self._stop.is_set():
                        return
                    if self._cached_bytes >= limit_bytes:
                        log.info("frame cache full at frame %d of %s", i, self.path)
                        return
                    if self._cached(i) is None:
                        self._keep(i, _encode(reader.read(i)))
            except InputError as exc:
                log.warning("stopped caching frames of %s: %s", self.path, exc)
            finally:
                reader.close()

        self._warmer = threading.Thread(target=run, name="mitori-frames", daemon=True)
        self._warmer.start()
        return self._warmer

    def close(self) -> None:
        """Stop :meth:`warm` and wait for it (a thread inside the decoder at interpreter exit aborts it)."""
        self._stop.set()
        if self._warmer is not None:
            self._warmer.join()
        with self._read_lock:
            self.footage.close()

    def image_path(self, index: int) -> Path | None:
        """The image file of frame ``index`` (None for a video)."""
        files = self.footage.image_files
        return None if files is None else files[self.check_index(index)]


def open_clip(path: str | os.PathLike, fps: float | None = None) -> Clip:
    """Open a video file, a folder of images (natural file-name order) or one image.

    Args:
        path: the clip.
        fps: its frame rate, overriding the container's (None: the container's; 30, warned, for images).

    Raises:
        FileNotFoundError: no such path.
        InputError: an unreadable video or image, a folder without images, a file that is neither.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: clip not found (a video, an image folder or an image)")
    if not (path.is_dir() or is_video(path) or path.suffix.lower() in IMAGE_SUFFIXES):
        raise InputError("not a clip: expected a video, an image folder or an image file", path)
    footage = open_footage(path, fps=fps)
    return Clip(footage, "video" if footage.kind == "video" else "folder" if path.is_dir() else "image")

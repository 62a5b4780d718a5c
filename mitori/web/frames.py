"""The clip the page shows: a video file, an image folder or one image, read through OpenCV, frame by index.

This is the web app's one adapter to frame reading (and to the optional 2D detector), kept small so that it can
switch to ``capture.footage`` (issue 12) by replacing :func:`open_clip`'s readers: the rest of the app only uses
:class:`Clip`'s ``frame_count``, ``size_wh``, ``fps``, ``image(i)``, ``jpeg(i)`` and ``image_path(i)``.

Frames are BGR ``(H, W, 3)`` uint8 arrays in the original image's pixels (OpenCV convention: the centre of the
top-left pixel is (0, 0)); JPEGs are encoded once per frame and kept in a byte-bounded LRU cache.
"""

from __future__ import annotations

import logging
import os
import re
import threading
from collections import OrderedDict
from pathlib import Path

import cv2
import numpy as np

from base.errors import ConfigError, InputError
from capture.calibration.images import is_video

log = logging.getLogger(__name__)

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")
#: JPEG quality of the frames sent to the page: visually lossless for clicking, ~4x smaller than PNG.
JPEG_QUALITY = 90
#: Bytes of encoded frames kept (a 1080p JPEG at quality 90 is ~0.2-0.5 MB, so several hundred frames).
CACHE_BYTES = 256 << 20


def _natural_key(path: Path):
    """``frame_2`` before ``frame_10``: digits compare as numbers."""
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", path.name)]


def _decode_image(path: Path) -> np.ndarray:
    """``(H, W, 3)`` BGR uint8 of an image file; InputError naming it when unreadable."""
    data = np.fromfile(path, dtype=np.uint8)
    image = cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None
    if image is None:
        raise InputError("not a readable image (empty, corrupt or not an image file)", path)
    return image


class _Video:
    """Random access into a video through one ``cv2.VideoCapture``: sequential reads are cheap, a jump seeks."""

    def __init__(self, path: Path):
        self.path = path
        self._capture = cv2.VideoCapture(str(path))
        if not self._capture.isOpened():
            raise InputError("not a readable video (corrupt, empty or not a video file)", path)
        self.frame_count = int(self._capture.get(cv2.CAP_PROP_FRAME_COUNT))
        fps = float(self._capture.get(cv2.CAP_PROP_FPS))
        self.fps = fps if np.isfinite(fps) and fps > 0 else None
        self._next = 0
        first = self.read(0)
        self.size_wh = (first.shape[1], first.shape[0])
        if self.frame_count <= 0:
            raise InputError("the video reports no frames", path)

    def read(self, index: int) -> np.ndarray:
        if index != self._next:
            self._capture.set(cv2.CAP_PROP_POS_FRAMES, index)
        ok, frame = self._capture.read()
        if not ok:
            self._next = -1
            raise InputError(f"frame {index} could not be decoded (the container reports "
                             f"{self.frame_count} frames)", self.path)
        self._next = index + 1
        return frame


class _Images:
    """An image folder (natural order of file names) or one image."""

    def __init__(self, files: list[Path]):
        self.files = files
        self.frame_count = len(files)
        self.fps = None
        first = _decode_image(files[0])
        self.size_wh = (first.shape[1], first.shape[0])

    def read(self, index: int) -> np.ndarray:
        image = _decode_image(self.files[index])
        if (image.shape[1], image.shape[0]) != self.size_wh:
            raise InputError(f"image is {image.shape[1]}x{image.shape[0]} but {self.files[0].name} is "
                             f"{self.size_wh[0]}x{self.size_wh[1]}; all frames of a clip must have one size",
                             self.files[index])
        return image


class Clip:
    """The frames of one broadcast clip, read on demand and cached as JPEG.

    Attributes:
        path: the video file, image folder or image.
        kind: ``"video"``, ``"folder"`` or ``"image"``.
        frame_count: number of frames (a video's from its container).
        size_wh: ``(width, height)`` pixels.
        fps: frames per second from the container, or None (images carry none).
    """

    def __init__(self, path: Path, kind: str, reader):
        self.path, self.kind, self._reader = path, kind, reader
        self.frame_count, self.size_wh, self.fps = reader.frame_count, reader.size_wh, reader.fps
        self._lock = threading.Lock()
        self._jpegs: OrderedDict[int, bytes] = OrderedDict()
        self._cached_bytes = 0
        self._stop, self._warmer = threading.Event(), None

    def check_index(self, index: int) -> int:
        """``index`` when it names a frame; InputError otherwise."""
        if not 0 <= index < self.frame_count:
            raise InputError(f"frame {index} is outside the clip (frames 0..{self.frame_count - 1})", self.path)
        return index

    def image(self, index: int) -> np.ndarray:
        """Frame ``index`` as ``(H, W, 3)`` BGR uint8."""
        self.check_index(index)
        with self._lock:
            return self._reader.read(index)

    def jpeg(self, index: int) -> bytes:
        """Frame ``index`` as JPEG bytes, encoded once and cached (LRU, :data:`CACHE_BYTES`)."""
        with self._lock:
            data = self._jpegs.get(index)
            if data is not None:
                self._jpegs.move_to_end(index)
                return data
        ok, buf = cv2.imencode(".jpg", self.image(index), [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
        data = buf.tobytes()
        with self._lock:
            if index not in self._jpegs:
                self._jpegs[index] = data
                self._cached_bytes += len(data)
            while self._cached_bytes > CACHE_BYTES and len(self._jpegs) > 1:
                self._cached_bytes -= len(self._jpegs.popitem(last=False)[1])
        return data

    def warm(self, limit_bytes: int = CACHE_BYTES // 2) -> threading.Thread:
        """Encode frames 0, 1, 2, ... into the cache on a background thread (sequential decoding is cheap, seeking
        is not), until the cache holds ``limit_bytes`` or the clip ends; a frame that cannot be read stops it."""
        def run():
            for i in range(self.frame_count):
                if self._stop.is_set():
                    return
                if self._cached_bytes >= limit_bytes:
                    log.info("frame cache full at frame %d of %s", i, self.path)
                    return
                try:
                    self.jpeg(i)
                except InputError as exc:
                    log.warning("stopped caching frames of %s: %s", self.path, exc)
                    return

        self._warmer = threading.Thread(target=run, name="mitori-frames", daemon=True)
        self._warmer.start()
        return self._warmer

    def close(self) -> None:
        """Stop :meth:`warm` and wait for it (a thread inside the decoder at interpreter exit aborts it)."""
        self._stop.set()
        if self._warmer is not None:
            self._warmer.join()

    def image_path(self, index: int) -> Path | None:
        """The image file of frame ``index`` (None for a video)."""
        return self._reader.files[self.check_index(index)] if self.kind != "video" else None


def open_clip(path: str | os.PathLike) -> Clip:
    """Open a video file, a folder of images (natural file-name order) or one image.

    Raises:
        FileNotFoundError: no such path.
        InputError: an unreadable video or image, a folder without images.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: clip not found (a video, an image folder or an image)")
    if path.is_dir():
        files = sorted((p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file()),
                       key=_natural_key)
        if not files:
            raise InputError(f"no images ({', '.join(IMAGE_SUFFIXES)}) in the folder", path)
        return Clip(path, "folder", _Images(files))
    if is_video(path):
        return Clip(path, "video", _Video(path))
    if path.suffix.lower() in IMAGE_SUFFIXES:
        return Clip(path, "image", _Images([path]))
    raise InputError("not a clip: expected a video, an image folder or an image file", path)


def require_detector() -> None:
    """ConfigError unless the optional 2D detector (``mitori[detect]``, package ``capture.detect``) is importable."""
    import importlib.util

    if importlib.util.find_spec("capture.detect") is None:
        raise ConfigError("--detect needs the 2D pose detector, which is not installed: install mitori[detect]")


def propose_joints(clip: Clip, index: int) -> dict[str, tuple[float, float, float]]:
    """The 2D detector's joints in frame ``index``: ``{joint: (x, y, score)}`` pixels, limb joints only.

    This is the app's single call into ``capture.detect`` (issue 12); its interface is adapted here only.

    Raises:
        ConfigError: the detector is not installed (``install mitori[detect]``).
    """
    from base.joints import LIMB_JOINTS

    require_detector()
    from capture import detect  # noqa: PLC0415 - optional extra

    xy, score, names = detect.detect_image(clip.image(index))
    out = {}
    for name, (x, y), s in zip(names, np.asarray(xy, float), np.asarray(score, float)):
        if name in LIMB_JOINTS and np.isfinite(x) and np.isfinite(y) and s > 0:
            out[name] = (float(x), float(y), float(s))
    return out

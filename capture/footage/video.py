"""Video files through OpenCV's decoder: an exact frame count, per-frame container timestamps, random access.

The container's frame count (``CAP_PROP_FRAME_COUNT``) is a header value that a truncated or damaged file still
claims, and per-frame presentation times are only known by reading. So opening a video lists its packets
without decoding them (OpenCV's raw mode, ``CAP_PROP_FORMAT = -1``: microseconds per frame), takes their sorted
presentation times as the frames' timestamps, and checks that the last frame decodes where it should. If raw
mode is unavailable, packets are missing, or the last frame does not decode, every frame is decoded instead
(``grab``, 4-7 ms per 1080p frame), which gives the exact count of frames that decode. On the demo's videos
(H.264 with B-frames, VP9) and the codecs OpenCV writes, both ways give identical counts and timestamps.

Random access (:meth:`VideoFile.read`) keeps the decoder where the last read left it and reaches a frame by
whichever of three ways decodes the fewest frames: grabbing forward from there, seeking (OpenCV's FFmpeg backend
lands on the last keyframe at least :data:`SEEK_MARGIN` frames before the target and decodes forward), or
reopening the file and reading from its start. The packet scan records which frames are keyframes, so the cost of
each way is known: on the demo's videos, which have a keyframe only every 60 or more frames, a jump ahead grabs
forward however far it is, and a seek costs as much as reading from the start. Without keyframes (no raw mode)
frames up to :data:`GRAB_AHEAD` ahead are grabbed and anything else seeks. A seek is checked against the scanned
timestamp of the frame it should land on; where a container seeks inexactly the file is re-read from the start
instead. A small LRU cache serves frames asked for again (an annotation tool going back and forth).
"""

from __future__ import annotations

import copy
import logging
import os
from pathlib import Path

import cv2
import numpy as np

from base.errors import InputError
from base.files import quiet_fd2
from capture.footage.cache import CACHE_FRAMES, FrameCache

log = logging.getLogger(__name__)

VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv", ".m4v", ".webm", ".mpg", ".mpeg", ".wmv", ".mts")
GRAB_AHEAD = 48        # frames: grabbing forward this far is cheaper than a seek (4-7 ms vs 300-400 ms)
SEEK_MARGIN = 16       # frames: OpenCV's FFmpeg seek starts at the last keyframe before target - 16 (cap_ffmpeg_impl)
REOPEN_FRAMES = 3      # frames: opening the file again costs about as much as decoding this many (10-22 ms, demo)
LOST_FRAMES_TOLERATED = 2  # a container claiming up to this many frames more than decode is only warned about
NOT_A_VIDEO = "not a readable video (corrupt, truncated, empty or not a video file)"


def is_video(path) -> bool:
    """True for a path whose suffix names a video container (:data:`VIDEO_SUFFIXES`)."""
    return isinstance(path, (str, os.PathLike)) and Path(path).suffix.lower() in VIDEO_SUFFIXES


def _check_file(path: Path) -> None:
    if not path.is_file():
        raise FileNotFoundError(f"{path}: video file not found")
    if path.stat().st_size == 0:
        raise InputError("video file is empty", path)


def _open_capture(path: Path) -> cv2.VideoCapture:
    capture = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    if not capture.isOpened():
        capture.release()
        raise InputError(NOT_A_VIDEO, path)
    return capture


def claimed_frame_count(path: str | os.PathLike) -> int:
    """Check quickly that a video opens and its first frame decodes; the frame count its container claims.

    For checking many inputs before any work starts; the exact count is :class:`VideoFile`'s (a scan of the file).

    Raises:
        FileNotFoundError: no such file.
        InputError: the file is empty or not a readable video.
    """
    path = Path(path)
    _check_file(path)
    with quiet_fd2():
        capture = _open_capture(path)
        try:
            if not capture.grab():
                raise InputError(NOT_A_VIDEO, path)
            return max(int(round(capture.get(cv2.CAP_PROP_FRAME_COUNT))), 0)
        finally:
            capture.release()


class VideoFile:
    """One video file, its frames counted on opening.

    Attributes:
        path: the file.
        frame_count: frames that decode (exact, see the module docstring).
        header_frame_count: what the container claims (``CAP_PROP_FRAME_COUNT``).
        fps: the container's frame rate (``CAP_PROP_FPS``); NaN if it gives none.
        timestamps_ms: ``(frame_count,)`` presentation time of each frame from the container, ms.
        size_wh: ``(width, height)`` of the decoded frames, pixels.
        codec: the stream's FourCC (``h264``, ``VP90``), for messages.
        scan: how the frames were counted: ``"packets"`` (fast) or ``"decoded"`` (every frame).
        keyframes: ``(K,)`` sorted numbers of the frames that are keyframes (from the packet scan), or None when
            not known (``scan == "decoded"``).
    """

    def __init__(self, path: str | os.PathLike, cache_frames: int = CACHE_FRAMES):
        self.path = Path(path)
        _check_file(self.path)
        with quiet_fd2():
            capture = _open_capture(self.path)
            try:
                self._read_header(capture)
            finally:
                capture.release()
            packets = self._packet_times()
            stamps, self.keyframes = packets if packets is not None else (None, None)
            self.scan = "packets"
            if stamps is None or self.header_frame_count - len(stamps) > LOST_FRAMES_TOLERATED or \
                    not self._last_frame_decodes(stamps):
                stamps, self.keyframes, self.scan = self._decoded_times(), None, "decoded"
        self.timestamps_ms = stamps
        self.frame_count = len(stamps)
        self._check_count()
        # a seek is checked by the timestamp it lands on, which identifies a frame only if all differ
        self._seekable = bool(np.all(np.diff(self.timestamps_ms) > 0))
        self._capture: cv2.VideoCapture | None = None
        self._next = 0                      # the frame the open capture decodes next
        self._cache = FrameCache(cache_frames)

    def _read_header(self, capture: cv2.VideoCapture) -> None:
        self.header_frame_count = max(int(round(capture.get(cv2.CAP_PROP_FRAME_COUNT))), 0)
        fps = capture.get(cv2.CAP_PROP_FPS)
        self.fps = float(fps) if np.isfinite(fps) and fps > 0 else float("nan")
        self.codec = int(capture.get(cv2.CAP_PROP_FOURCC)).to_bytes(4, "little").decode("latin-1").strip("\0 ")
        self.size_wh = (int(capture.get(cv2.CAP_PROP_FRAME_WIDTH)), int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT)))

    def _packet_times(self) -> tuple[np.ndarray, np.ndarray | None] | None:
        """Presentation times of the video packets, sorted (decode order differs with B-frames), and the frame
        numbers of the keyframes among them (None if OpenCV does not say); None when the backend has no raw mode."""
        capture = _open_capture(self.path)
        key_flag = getattr(cv2, "CAP_PROP_LRF_HAS_KEY_FRAME", None)
        try:
            if not capture.set(cv2.CAP_PROP_FORMAT, -1):
                return None
            stamps, keys = [], []
            while capture.grab():
                stamps.append(capture.get(cv2.CAP_PROP_POS_MSEC))
                keys.append(key_flag is not None and capture.get(key_flag) > 0)
            order = np.sort(np.asarray(stamps, dtype=float))
            keyframes = np.unique(np.searchsorted(order, np.asarray(stamps)[np.asarray(keys, dtype=bool)]))
            return order, (keyframes if len(keyframes) and keyframes[0] == 0 else None)
        finally:
            capture.release()

    def _last_frame_decodes(self, stamps: np.ndarray) -> bool:
        """Whether frame ``len(stamps) - 1`` decodes, with the size the header gives, at the last timestamp."""
        if not len(stamps):
            return False
        capture = _open_capture(self.path)
        try:
            if len(stamps) - 1 > GRAB_AHEAD:
                capture.set(cv2.CAP_PROP_POS_FRAMES, len(stamps) - 1)
            else:
                for _ in range(len(stamps) - 1):
                    capture.grab()
            ok, frame = capture.read()
            return bool(ok and (frame.shape[1], frame.shape[0]) == self.size_wh
                        and abs(capture.get(cv2.CAP_PROP_POS_MSEC) - stamps[-1]) <= 1e-6)
        finally:
            capture.release()

    def _decoded_times(self) -> np.ndarray:
        """Presentation times of every frame that decodes (``grab`` through the file)."""
        capture = _open_capture(self.path)
        try:
            stamps = []
            while capture.grab():
                stamps.append(capture.get(cv2.CAP_PROP_POS_MSEC))
            if stamps:
                self.size_wh = (int(capture.get(cv2.CAP_PROP_FRAME_WIDTH)),
                                int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT)))
            return np.asarray(stamps, dtype=float)
        finally:
            capture.release()

    def _check_count(self) -> None:
        n, claimed = self.frame_count, self.header_frame_count
        if n == 0:
            raise InputError("no frame of this video can be decoded (corrupt, truncated or empty)", self.path)
        if claimed - n > LOST_FRAMES_TOLERATED:
            raise InputError(f"truncated or damaged: the container says {claimed} frames but only the first {n} "
                             "decode", self.path)
        if claimed != n:
            log.warning("%s: the container says %d frames, %d decode; using %d", self.path, claimed, n, n)

    # -- random access -------------------------------------------------------------------------------------

    def read(self, index: int) -> np.ndarray:
        """Frame ``index`` (0-based, in file order) as ``(H, W, 3)`` uint8 BGR.

        Raises:
            IndexError: ``index`` outside ``[0, frame_count)``.
            InputError: the frame no longer decodes (the file changed since it was opened).
        """
        index = int(index)
        if not 0 <= index < self.frame_count:
            raise IndexError(f"{self.path}: frame {index} outside 0..{self.frame_count - 1}")
        return self._cache.get(index, self._decode)

    def _decode(self, index: int) -> np.ndarray:
        way = self._way_to(index)
        if way == "forward":
            return self._read_forward(index)
        if way == "seek":
            if self._capture is None:
                self._reopen()
            frame = self._seek_read(index)
            if frame is not None:
                return frame
            log.debug("%s: seeking to frame %d is inexact; reading from the start", self.path, index)
        self._reopen()
        return self._read_forward(index)

    def _way_to(self, index: int) -> str:
        """``"forward"``, ``"seek"`` or ``"restart"``: how to reach frame ``index`` decoding the fewest frames."""
        ahead = index - self._next if self._capture is not None and index >= self._next else None
        if self.keyframes is None:
            if ahead is not None and ahead <= GRAB_AHEAD:
                return "forward"
            return "seek" if index > GRAB_AHEAD and self._seekable else "restart"
        cost = {"forward": ahead} if ahead is not None else {}
        cost["restart"] = REOPEN_FRAMES + index
        if self._seekable and index > 0:
            start = self.keyframes[np.searchsorted(self.keyframes, max(index - SEEK_MARGIN, 0), "right") - 1]
            cost["seek"] = (0 if self._capture is not None else REOPEN_FRAMES) + index - int(start)
        return min(cost, key=cost.get)      # ties: forward, then restart, then seek (the order they are added in)

    def _read_forward(self, index: int) -> np.ndarray:
        while self._next < index:
            if not self._capture.grab():
                raise InputError(f"frame {self._next} no longer decodes (was the file changed?)", self.path)
            self._next += 1
        ok, frame = self._capture.read()
        if not ok:
            raise InputError(f"frame {index} no longer decodes (was the file changed?)", self.path)
        self._next += 1
        return frame

    def _seek_read(self, index: int) -> np.ndarray | None:
        """Seek to ``index`` and read it; None unless the frame read carries that frame's scanned timestamp."""
        with quiet_fd2():
            self._capture.set(cv2.CAP_PROP_POS_FRAMES, index)
            ok, frame = self._capture.read()
        if not ok or abs(self._capture.get(cv2.CAP_PROP_POS_MSEC) - self.timestamps_ms[index]) > 1e-6:
            return None
        self._next = index + 1
        return frame

    def _reopen(self) -> None:
        self.close()
        with quiet_fd2():
            self._capture = _open_capture(self.path)
        self._next = 0

    def twin(self) -> VideoFile:
        """A reader of the same file with its own decoder and cache, sharing this one's scan (no re-scan)."""
        other = copy.copy(self)
        other._capture, other._next, other._cache = None, 0, FrameCache(self._cache.size)
        return other

    def close(self) -> None:
        """Release the decoder (reads reopen it)."""
        if self._capture is not None:
            self._capture.release()
            self._capture = None

    def __enter__(self) -> VideoFile:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

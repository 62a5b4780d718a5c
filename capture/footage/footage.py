"""Footage: the frames of a video file or an image folder, a frame range and stride, timestamps and frame rate.

:func:`open_footage` is the front door. Frame numbers are always the source's own (0-based, in file order), so a
range or stride never renumbers frames: ``frame_indices`` says which ones were selected, and keypoints written
from them keep those numbers.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from base.errors import InputError
from capture.footage.image_files import IMAGE_SUFFIXES, ImageFolder
from capture.footage.video import VideoFile

log = logging.getLogger(__name__)

DEFAULT_FPS = 30.0        # used, with a warning, when neither the source nor the caller gives a frame rate
FPS_MISMATCH = 0.01       # relative difference between the container's fps and its timestamps that is reported


class Footage:
    """Selected frames of one video file or image folder (use :func:`open_footage`).

    Attributes:
        path: the video file or image folder.
        kind: ``"video"`` or ``"images"``.
        frame_indices: ``(F,)`` source frame numbers selected (``start, start + step, ...``).
        timestamps_s: ``(F,)`` time of each selected frame, seconds: the container's presentation times, or
            ``frame number / fps`` when the frame rate was given (``fps=``) or the source has no times.
        fps: frames per second of the source.
        fps_source: where ``fps`` came from: ``"container"``, ``"argument"`` or ``"default"`` (guessed, warned).
        size_wh: ``(width, height)`` of every frame, pixels.
        source_frame_count: frames in the whole source (exact: a video is scanned on opening).
    """

    def __init__(self, source: VideoFile | ImageFolder, frame_indices: np.ndarray, fps: float, fps_source: str,
                 timestamps_s: np.ndarray):
        self._source = source
        self.path = source.path
        self.kind = "video" if isinstance(source, VideoFile) else "images"
        self.frame_indices = frame_indices
        self.fps = fps
        self.fps_source = fps_source
        self.timestamps_s = timestamps_s
        self.size_wh = tuple(source.size_wh)
        self.source_frame_count = source.frame_count
        for arr in (self.frame_indices, self.timestamps_s):
            arr.setflags(write=False)

    @property
    def image_files(self) -> tuple[Path, ...] | None:
        """The image file of each source frame (frame ``i`` is ``image_files[i]``); None for a video."""
        return None if self.kind == "video" else tuple(self._source.files)

    @property
    def frame_count(self) -> int:
        """F, the number of selected frames."""
        return len(self.frame_indices)

    def __len__(self) -> int:
        return self.frame_count

    def __iter__(self) -> Iterator[tuple[int, np.ndarray]]:
        """Yield ``(frame number, (H, W, 3) uint8 BGR image)`` for every selected frame, in order (read-only arrays)."""
        for index in self.frame_indices:
            yield int(index), self._source.read(int(index))

    def read(self, index: int) -> np.ndarray:
        """Source frame ``index`` (any frame of the source, selected or not) as a read-only ``(H, W, 3)`` BGR array.

        Raises:
            IndexError: no such frame.
        """
        return self._source.read(index)

    def twin(self) -> Footage:
        """The same frames through a reader of their own (decoder position, frame cache), sharing this one's scan of
        the source: for a second thread (reading is not thread-safe), or a sequential pass that should not move
        the decoder another user of this footage is reading with."""
        return Footage(self._source.twin(), self.frame_indices, self.fps, self.fps_source, self.timestamps_s)

    def close(self) -> None:
        self._source.close()

    def __enter__(self) -> Footage:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return (f"Footage({str(self.path)!r}, {self.kind}, {self.frame_count} of {self.source_frame_count} frames, "
                f"{self.size_wh[0]}x{self.size_wh[1]}, {self.fps:g} fps [{self.fps_source}])")


def open_footage(path: str | os.PathLike, start: int = 0, stop: int | None = None, step: int = 1,
                 fps: float | None = None) -> Footage:
    """Open a video file or a folder of images.

    Args:
        path: a video file OpenCV's FFmpeg backend decodes (``.mp4`` H.264 or VP9, ``.avi``, ``.mkv``, ...), a
            folder of image files (sorted naturally) or one image file (:data:`IMAGE_SUFFIXES`; one frame).
        start: first source frame to select (0-based).
        stop: select frames before this one (exclusive, like ``range``); None for the end. Past the end means
            the end.
        step: select every ``step``-th frame.
        fps: frames per second, overriding the container's rate and timestamps (required for a faithful time
            axis of an image folder; without it 30 is assumed, with a warning).

    Raises:
        FileNotFoundError: no such file or folder.
        InputError: not a readable video (names the file: empty, garbage, truncated), no images, or a range that
            selects no frame.
        ValueError: ``step`` < 1, ``start`` < 0, or ``fps`` not positive.
    """
    path = Path(path)
    _check_arguments(start, stop, step, fps)
    if path.is_dir() or (path.is_file() and path.suffix.lower() in IMAGE_SUFFIXES):
        source: VideoFile | ImageFolder = ImageFolder(path)
    elif path.exists():
        source = VideoFile(path)
    else:
        raise FileNotFoundError(f"{path}: video file, image folder or image not found")
    indices = _select(source.frame_count, start, stop, step, path)
    rate, origin = _frame_rate(source, fps)
    stamps = _timestamps(source, indices, rate, origin)
    return Footage(source, indices, rate, origin, stamps)


def _check_arguments(start, stop, step, fps) -> None:
    if int(step) != step or step < 1:
        raise ValueError(f"step must be a positive integer, got {step}")
    if int(start) != start or start < 0:
        raise ValueError(f"start must be a frame number >= 0, got {start}")
    if stop is not None and (int(stop) != stop or stop <= start):
        raise ValueError(f"stop must be a frame number after start ({start}), got {stop}")
    if fps is not None and not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a positive number, got {fps}")


def _select(count: int, start: int, stop: int | None, step: int, path: Path) -> np.ndarray:
    if start >= count:
        raise InputError(f"start frame {start} is past the last frame ({count - 1})", path)
    if stop is not None and stop > count:
        log.info("%s: stop frame %d is past the end; stopping at the last frame (%d)", path, stop, count - 1)
    return np.arange(int(start), count if stop is None else min(int(stop), count), int(step))


def _frame_rate(source, fps: float | None) -> tuple[float, str]:
    """The frame rate and where it came from; warns where it is guessed or inconsistent."""
    if fps is not None:
        return float(fps), "argument"
    if np.isfinite(source.fps):
        if _has_times(source, at_least=2):
            interval = _mean_interval_s(source.timestamps_ms)
            if abs(interval * source.fps - 1.0) > FPS_MISMATCH:
                log.warning("%s: the container says %.4g fps but its frames are %.4g s apart (%.4g fps); keeping "
                            "its timestamps", source.path, source.fps, interval, 1.0 / interval)
        return float(source.fps), "container"
    if _has_times(source, at_least=2):
        return 1.0 / _mean_interval_s(source.timestamps_ms), "container"
    what = ("no frame rate in the container" if not isinstance(source, ImageFolder) else
            "a folder of images records no frame rate" if source.path.is_dir() else "an image records no frame rate")
    log.warning("%s: %s; assuming %g fps (give the real rate with fps=/--fps)", source.path, what, DEFAULT_FPS)
    return DEFAULT_FPS, "default"


def _mean_interval_s(stamps_ms: np.ndarray) -> float:
    """Seconds between frames over the whole clip: immune to a container's time base rounding (WebM: 1 ms)."""
    return float(stamps_ms[-1] - stamps_ms[0]) / (len(stamps_ms) - 1) / 1000.0


def _has_times(source, at_least: int = 1) -> bool:
    stamps = getattr(source, "timestamps_ms", None)
    if stamps is None or len(stamps) < at_least:
        return False
    return bool(np.all(np.isfinite(stamps)) and np.all(np.diff(stamps) > 0))


def _timestamps(source, indices: np.ndarray, rate: float, origin: str) -> np.ndarray:
    if origin == "container" and _has_times(source):
        return source.timestamps_ms[indices] / 1000.0
    if isinstance(source, VideoFile) and origin == "container":
        log.warning("%s: the container's timestamps are missing or not increasing; using frame number / %g fps",
                    source.path, rate)
    return indices / rate

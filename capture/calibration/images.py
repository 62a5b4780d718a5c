"""Reading calibration images and videos: one clear error per bad file.

Images are decoded from bytes read in Python (``cv2.imdecode``), so a missing file is a ``FileNotFoundError``
and an empty, truncated or non-image file an :class:`~base.errors.InputError` naming it, with nothing
printed by OpenCV. Videos are opened with ``cv2.VideoCapture``; FFmpeg writes its complaints about a broken
container straight to file descriptor 2, so that is silenced while a video is opened.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterable, Iterator
from pathlib import Path

import cv2
import numpy as np

from base.errors import InputError
from base.files import quiet_fd2

log = logging.getLogger(__name__)

VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv", ".m4v", ".webm", ".mpg", ".mpeg", ".wmv", ".mts")

ImageSource = str | os.PathLike | np.ndarray


def is_video(path) -> bool:
    """True for a path whose suffix names a video container."""
    return isinstance(path, (str, os.PathLike)) and Path(path).suffix.lower() in VIDEO_SUFFIXES


def read_image(path: str | os.PathLike, colour: bool = False) -> np.ndarray:
    """Read an image file as ``(H, W)`` uint8 grey, or ``(H, W, 3)`` BGR with ``colour``.

    Raises:
        FileNotFoundError: no such file.
        InputError: the file is empty, corrupt or not an image.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: image file not found")
    data = np.fromfile(path, dtype=np.uint8)
    if data.size == 0:
        raise InputError("image file is empty", path)
    image = cv2.imdecode(data, cv2.IMREAD_COLOR if colour else cv2.IMREAD_GRAYSCALE)
    if image is None:
        raise InputError("not a readable image (corrupt, truncated or not an image file)", path)
    return image


def video_frames(path: str | os.PathLike, every_n: int = 1) -> Iterator[np.ndarray]:
    """Yield every ``every_n``-th frame of a video as ``(H, W)`` uint8 grey, from frame 0.

    Raises:
        FileNotFoundError: no such file.
        InputError: the file is not a readable video, or has no frames.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: video file not found")
    if every_n < 1:
        raise InputError(f"every_n must be at least 1, got {every_n}")
    with quiet_fd2():
        capture = cv2.VideoCapture(str(path))
        ok, frame = capture.read() if capture.isOpened() else (False, None)
    if not ok:
        capture.release()
        raise InputError("not a readable video (corrupt, empty or not a video file)", path)
    try:
        index = 0
        while ok:
            if index % every_n == 0:
                yield cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY) if frame.ndim == 3 else frame
            ok, frame = capture.read()
            index += 1
    finally:
        capture.release()


def iter_images(sources, every_n: int = 1) -> Iterator[tuple[str, np.ndarray]]:
    """Yield ``(label, image)`` for image files, arrays, or a video (one path, or paths, sampled every ``every_n``).

    ``sources`` is one path (image or video), an array, or an iterable of these. Labels are file names
    (``clip.mp4#30`` for video frames) or ``array[i]``.
    """
    if isinstance(sources, (str, os.PathLike, np.ndarray)):
        sources = [sources]
    for i, source in enumerate(sources):
        if isinstance(source, np.ndarray):
            yield f"array[{i}]", source
        elif is_video(source):
            for k, frame in enumerate(video_frames(source, every_n)):
                yield f"{source}#{k * every_n}", frame
        elif isinstance(source, (str, os.PathLike)):
            yield str(source), read_image(source)
        else:
            raise InputError(f"image {i}: expected a file path or an array, got {type(source).__name__}")


def check_same_size(items: Iterable[tuple[str, tuple[int, int]]]) -> tuple[int, int] | None:
    """The common ``(width, height)`` of labelled image sizes; InputError naming the first odd one out."""
    first = None
    for label, wh in items:
        if first is None:
            first = (label, wh)
        elif tuple(wh) != tuple(first[1]):
            raise InputError(f"{label}: image is {wh[0]}x{wh[1]} but {first[0]} is {first[1][0]}x{first[1][1]}; "
                             "all images of one camera must have the same size")
    return None if first is None else tuple(first[1])

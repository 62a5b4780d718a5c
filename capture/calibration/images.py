"""Calibration views: image files, arrays or a video as labelled grey images, and one size per camera.

Files are read by :mod:`capture.footage`, the one reader of images (:func:`~capture.footage.image_files.read_image`)
and videos (:class:`~capture.footage.video.VideoFile`: exact frame counts, a truncated video refused), so a bad
file is one clear error naming it, the same one ``mitori detect`` gives.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterable, Iterator

import cv2
import numpy as np

from base.errors import InputError
from capture.footage.image_files import read_image
from capture.footage.video import VideoFile, is_video

log = logging.getLogger(__name__)

ImageSource = str | os.PathLike | np.ndarray


def video_frames(path: str | os.PathLike, every_n: int = 1) -> Iterator[tuple[int, np.ndarray]]:
    """Yield ``(frame number, (H, W) uint8 grey)`` for every ``every_n``-th frame of a video, from frame 0.

    Raises:
        FileNotFoundError: no such file.
        InputError: the file is empty, not a readable video, or truncated (see :class:`VideoFile`).
    """
    if every_n < 1:
        raise InputError(f"every_n must be at least 1, got {every_n}")
    with VideoFile(path) as video:
        for index in range(0, video.frame_count, every_n):
            yield index, cv2.cvtColor(video.read(index), cv2.COLOR_BGR2GRAY)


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
            for index, frame in video_frames(source, every_n):
                yield f"{source}#{index}", frame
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

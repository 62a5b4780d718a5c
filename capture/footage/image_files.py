"""Image files: reading one (the one image reader of mitori), and a folder of them as footage, one image per
frame in natural order (``img_2`` before ``img_10``).

Images are decoded from bytes read in Python (``cv2.imdecode``), so a missing file is a ``FileNotFoundError``
and an empty, truncated or non-image file an :class:`~base.errors.InputError` naming it, with nothing printed
by OpenCV.
"""

from __future__ import annotations

import copy
import os
import re
from pathlib import Path

import cv2
import numpy as np

from base.errors import InputError
from capture.footage.cache import CACHE_FRAMES, FrameCache

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".pgm", ".ppm")


def read_image(path: str | os.PathLike, colour: bool = False) -> np.ndarray:
    """Read an image file as ``(H, W)`` uint8 grey, or ``(H, W, 3)`` uint8 BGR with ``colour``.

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


def natural_key(name: str) -> tuple:
    """Sort key that orders runs of digits by value: ``img_2`` < ``img_10`` (case-insensitive otherwise)."""
    return tuple((0, int(part), part) if part.isdigit() else (1, 0, part.lower())
                 for part in re.split(r"(\d+)", name) if part)


class ImageFolder:
    """The image files of one folder (or one image file: footage of one frame), read on demand.

    Attributes:
        path: the folder (or the image file).
        files: the image files in natural order; frame ``i`` is ``files[i]``.
        frame_count: ``len(files)``.
        size_wh: ``(width, height)`` of the first image; every other image must match it.
    """

    fps = float("nan")      # a folder of images records no frame rate
    codec = "images"

    def __init__(self, path: str | os.PathLike, cache_frames: int = CACHE_FRAMES):
        self.path = Path(path)
        if self.path.is_file() and self.path.suffix.lower() in IMAGE_SUFFIXES:
            self.files = [self.path]
        elif self.path.is_dir():
            self.files = sorted((p for p in self.path.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES),
                                key=lambda p: natural_key(p.name))
        else:
            raise FileNotFoundError(f"{self.path}: image folder not found")
        if not self.files:
            raise InputError(f"no image files ({', '.join(IMAGE_SUFFIXES)}) in this folder", self.path)
        self.frame_count = len(self.files)
        first = read_image(self.files[0], colour=True)
        self.size_wh = (first.shape[1], first.shape[0])
        self._cache = FrameCache(cache_frames)

    def read(self, index: int) -> np.ndarray:
        """Frame ``index`` as ``(H, W, 3)`` uint8 BGR.

        Raises:
            IndexError: ``index`` outside ``[0, frame_count)``.
            InputError: the image is unreadable or its size differs from the first image's.
        """
        index = int(index)
        if not 0 <= index < self.frame_count:
            raise IndexError(f"{self.path}: frame {index} outside 0..{self.frame_count - 1}")
        return self._cache.get(index, self._decode)

    def _decode(self, index: int) -> np.ndarray:
        image = read_image(self.files[index], colour=True)
        if (image.shape[1], image.shape[0]) != self.size_wh:
            raise InputError(f"image is {image.shape[1]}x{image.shape[0]} but {self.files[0].name} is "
                             f"{self.size_wh[0]}x{self.size_wh[1]}; all frames must have one size", self.files[index])
        return image

    def twin(self) -> ImageFolder:
        """A reader of the same files with its own frame cache (no second listing of the folder)."""
        other = copy.copy(self)
        other._cache = FrameCache(self._cache.size)
        return other

    def close(self) -> None:
        self._cache.clear()

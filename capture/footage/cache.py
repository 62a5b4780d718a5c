"""The last few decoded frames, for readers asked for the same frames again (an annotation tool paging back)."""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable

import numpy as np

CACHE_FRAMES = 8       # a 1088x1920 BGR frame is 6 MB


class FrameCache:
    """Least-recently-used frames by number; cached frames are read-only (callers copy before drawing)."""

    def __init__(self, size: int = CACHE_FRAMES):
        self.size = size
        self._frames: OrderedDict[int, np.ndarray] = OrderedDict()

    def get(self, index: int, decode: Callable[[int], np.ndarray]) -> np.ndarray:
        """Frame ``index`` from the cache, or ``decode(index)`` (then kept)."""
        if index in self._frames:
            self._frames.move_to_end(index)
            return self._frames[index]
        frame = decode(index)
        frame.setflags(write=False)
        self._frames[index] = frame
        while len(self._frames) > self.size:
            self._frames.popitem(last=False)
        return frame

    def clear(self) -> None:
        self._frames.clear()

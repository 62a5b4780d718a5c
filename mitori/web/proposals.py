"""Joint proposals on the page (``mitori annotate --detect``): the 2D pose detector of :mod:`capture.detect` on the
frame being annotated, for the person being annotated; the page shows them as rings the user accepts (``a``) or
drags into place.

The page asks with what it knows (:func:`parse_request`): ``near``, the frame's clicks (or, before any, those of
the nearest annotated frame), and ``view``, the part of the frame it shows when zoomed in. The detector looks
around ``near``, then in ``view``, then in the whole frame, until it finds someone (a far broadcast view's player
is too small for the whole frame: :mod:`capture.detect.one_image`); of the people found it keeps the one nearest
``near``, else the largest. Only the limb joints it sees (visibility >= ``capture.detect.run.MIN_SCORE``) are
proposed. One frame at a time, no tracking state: frames are annotated in any order.
"""

from __future__ import annotations

import importlib.util
import logging
import math
import threading

import numpy as np

from base.errors import ConfigError, InputError
from base.joints import LIMB_JOINTS

log = logging.getLogger(__name__)

REQUEST = 'expected {"near": {joint: [x, y], ...}, "view": [x0, y0, x1, y1]} (both optional)'


def require_detector() -> None:
    """ConfigError unless the LiteRT runtime that BlazePose runs on (``ai_edge_litert``) is importable."""
    if importlib.util.find_spec("ai_edge_litert") is None:
        raise ConfigError("--detect needs the LiteRT runtime of the 2D pose detector (ai-edge-litert), which is not "
                          "installed: pip install 'mitori[detect]'")


def _numbers(value, count: int, what: str) -> list[float]:
    if not (isinstance(value, list) and len(value) in count and
            all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)):
        raise InputError(f"detect request: {what} must be {' or '.join(map(str, count))} finite numbers, got "
                         f"{value!r}")
    return [float(v) for v in value]


def parse_request(body) -> tuple[dict[str, tuple[float, float]], tuple[float, ...] | None]:
    """The page's detect request -> ``(near, view)``: ``{limb joint: (x, y)}`` pixels and ``(x0, y0, x1, y1)``
    pixels or None. An empty body asks about the whole frame.

    Raises:
        InputError: not that shape (unknown keys or joints, non-finite numbers, an empty view).
    """
    if body is None:
        return {}, None
    if not isinstance(body, dict) or set(body) - {"near", "view"}:
        raise InputError(f"detect request: {REQUEST}")
    near = body.get("near") or {}
    if not isinstance(near, dict) or set(near) - set(LIMB_JOINTS):
        raise InputError(f"detect request: 'near' must map limb joints to pixels, got keys {sorted(near)[:5]}")
    points = {name: tuple(_numbers(xy, (2, 3), f"near.{name}")[:2]) for name, xy in near.items()}
    view = body.get("view")
    if view is not None:
        view = tuple(_numbers(view, (4,), "view"))
        if not (view[0] < view[2] and view[1] < view[3]):
            raise InputError(f"detect request: view must be [x0, y0, x1, y1] with x0 < x1 and y0 < y1, got {view}")
    return points, view


class Proposer:
    """The detector the page asks, one request at a time (a backend is not thread-safe).

    Args:
        conf: the detect settings (None: their defaults, BlazePose).
        backend: a ready :class:`~capture.detect.backend.PoseBackend` (default: the one ``conf`` names).

    Raises:
        ConfigError: the detector cannot be made (LiteRT missing: ``pip install 'mitori[detect]'``).
    """

    def __init__(self, conf=None, backend=None):
        from capture.detect import DetectConfig, make_backend

        conf = conf or DetectConfig()
        if backend is None and conf.backend == "blazepose":
            require_detector()
        self.backend = backend or make_backend(conf)
        self._lock = threading.Lock()
        names = list(self.backend.joint_names)
        self._limbs = [(j, names.index(j)) for j in LIMB_JOINTS if j in names]

    def propose(self, image: np.ndarray, near: dict, view) -> dict:
        """Proposals for one ``(H, W, 3)`` BGR frame: ``{"joints": {joint: [x, y, score]}, "region": [x0, y0, x1,
        y1] or None (where the person was found), "message": str}``; no joints when nobody was found."""
        from capture.detect import detect_image
        from capture.detect.run import MIN_SCORE

        reference = np.full((len(self.backend.joint_names), 2), np.nan)
        for joint, k in self._limbs:
            if joint in near:
                reference[k] = near[joint]
        with self._lock:
            person, region = detect_image(image, self.backend, reference if near else None,
                                          [view] if view is not None else [])
        if not len(person):
            looked = "around the clicks, " if near else ""
            return {"joints": {}, "region": None, "message": f"detector: nobody found ({looked}"
                    f"{'in the zoomed view, ' if view is not None else ''}in the whole frame); zoom onto the player "
                    "and press d"}
        joints = {j: [float(person.xy[0, k, 0]), float(person.xy[0, k, 1]), float(person.score[0, k])]
                  for j, k in self._limbs if person.score[0, k] >= MIN_SCORE and np.isfinite(person.xy[0, k]).all()}
        log.info("detector: %d limb joints in region %s", len(joints), region)
        return {"joints": joints, "region": [float(v) for v in region], "message":
                f"detector: {len(joints)} joints proposed{' (the person nearest the clicks)' if near else ''}: a "
                "accepts them, drag one to correct it"}

"""One image, one person: the person someone points at, for tools that work frame by frame (an annotation page)
rather than through footage in order (:func:`~capture.detect.tracking.track_people`).

The backend runs with no tracking state, on the image or on a region of it: a person 100-400 px tall in a 1080p
broadcast frame is too small for BlazePose's person detector over the whole frame (its 224-px input), and fills
it once the frame is cropped around them. Among the people found, the one nearest given points (the joints a
user clicked) is kept, else the largest.
"""

from __future__ import annotations

import numpy as np

from capture.detect.backend import People, PoseBackend
from capture.detect.tracking import merge_duplicates, pose_distance

WANTED = 4             # people the backend is asked for in each place looked in
MIN_REGION_PX = 64     # a region is grown (about its centre) to at least this width and height
REGION_SCALES = (2.0, 4.0)   # squares around given points, x their extent: when they span the body / part of it


def region_around(points: np.ndarray, image_wh, scale: float) -> tuple[int, int, int, int] | None:
    """The square region, inside the image, centred on ``(N, 2)`` pixel points, ``scale`` times their extent:
    ``(x0, y0, x1, y1)`` pixels (exclusive ends), or None without two finite points."""
    pts = points[np.isfinite(points).all(-1)]
    if len(pts) < 2:
        return None
    lo, hi = pts.min(0), pts.max(0)
    half = scale * float((hi - lo).max()) / 2
    return clip_region(((lo + hi) / 2 - half).tolist() + ((lo + hi) / 2 + half).tolist(), image_wh)


def clip_region(region, image_wh) -> tuple[int, int, int, int]:
    """``(x0, y0, x1, y1)`` pixels -> whole pixels inside the image (exclusive ends), grown or moved to be at
    least :data:`MIN_REGION_PX` wide and tall where the image is."""
    out = []
    for lo, hi, size in ((region[0], region[2], int(image_wh[0])), (region[1], region[3], int(image_wh[1]))):
        grow = max(0.0, MIN_REGION_PX - (hi - lo)) / 2
        lo, hi = int(np.floor(max(lo - grow, 0))), int(np.ceil(min(hi + grow, size)))
        if hi - lo < min(MIN_REGION_PX, size):          # at an edge, or outside the image
            lo = min(lo, size - min(MIN_REGION_PX, size))
            hi = lo + min(MIN_REGION_PX, size)
        out.append((lo, hi))
    (x0, x1), (y0, y1) = out
    return x0, y0, x1, y1


def detect_region(image: np.ndarray, backend: PoseBackend, region, wanted: int = WANTED) -> People:
    """Everyone the backend finds in one region of the image (cropped to :func:`clip_region` of ``region``),
    with no tracking state; ``xy`` and ``roi`` in pixels of the whole image."""
    x0, y0, x1, y1 = clip_region(region, image.shape[1::-1])
    found = merge_duplicates(backend.detect(np.ascontiguousarray(image[y0:y1, x0:x1]), None, wanted, 0.0))
    shift = np.array([x0, y0], dtype=float)
    return People(found.xy + shift, found.score, found.person_score,
                  np.concatenate([found.roi[:, :2] + shift, found.roi[:, 2:]], axis=1), found.state)


def detect_image(image: np.ndarray, backend: PoseBackend, near: np.ndarray | None = None, regions=(),
                 wanted: int = WANTED) -> tuple[People, tuple | None]:
    """Find one person in one image.

    Places looked in, in order: squares around ``near`` (:data:`REGION_SCALES`), each of ``regions``, the whole
    image. With ``near``, every place is looked in and the person nearest ``near`` (median joint distance) over
    all of them is kept: a square around a few joints may crop the person and give a wrong pose, which lies
    further from them. Without, the first place where someone is found gives its largest person.

    Args:
        image: ``(H, W, 3)`` uint8 BGR.
        backend: a :class:`~capture.detect.backend.PoseBackend`.
        near: ``(J, 2)`` pixels in ``backend.joint_names`` order, NaN where unknown (e.g. a user's clicks).
        regions: ``(x0, y0, x1, y1)`` pixel regions to look in before the whole image (e.g. a zoomed view).
        wanted: how many people the backend is asked for in each place.

    Returns:
        ``(person, region)``: :class:`~capture.detect.backend.People` with one person or none (pixels of the whole
        image), and the region it was found in (None when nobody was found).
    """
    wh = image.shape[1::-1]
    if near is not None and not np.isfinite(near).all(-1).any():
        near = None
    around = [region_around(near, wh, s) for s in REGION_SCALES] if near is not None else []
    places, seen = [], set()
    for region in [*around, *regions, (0, 0, *wh)]:
        if region is not None and clip_region(region, wh) not in seen:
            seen.add(clip_region(region, wh))
            places.append(tuple(region))
    best, best_d, where = People.none(len(backend.joint_names)), np.inf, None
    for region in places:
        found = detect_region(image, backend, region, wanted)
        if not len(found):
            continue
        if near is None:
            return found.take(np.array([int(np.argmax(np.nan_to_num(found.size_px(), nan=-1.0)))])), region
        d = [pose_distance(near, pose) for pose in found.xy]
        if min(d) < best_d or where is None:
            best, best_d, where = found.take(np.array([int(np.argmin(d))])), min(d), region
    return best, where

"""Contact sheets: a grid of sampled frames with the detected skeletons drawn on, left green and right red.

A person checks a camera's detections at a glance: the right person, every limb on the body, left and right
not swapped. Thumbnails are kept while the frames go by (:class:`Thumbnails`), so no frame is decoded twice.
"""

from __future__ import annotations

import os

import cv2
import numpy as np

from base.files import atomic_path
from base.joints import COCO_BONES

THUMB_HEIGHT = 400          # pixels of each tile
TITLE_HEIGHT = 32           # pixels of the title band
MIN_SCORE = 0.3             # joints under this confidence are drawn as rings, not dots
LEFT, RIGHT, CENTRE = (60, 200, 60), (40, 40, 230), (230, 230, 230)     # BGR
EXTRA_BONES = (("left_ankle", "left_heel"), ("left_heel", "left_big_toe"), ("left_ankle", "left_big_toe"),
               ("right_ankle", "right_heel"), ("right_heel", "right_big_toe"), ("right_ankle", "right_big_toe"))


class Thumbnails:
    """Collects downscaled copies of chosen frames as they stream past (pass :meth:`add` as ``on_frame``)."""

    def __init__(self, frame_numbers: np.ndarray, positions: np.ndarray):
        self.wanted = {int(frame_numbers[p]): int(p) for p in positions}
        self.images: dict[int, tuple[np.ndarray, float]] = {}      # position -> (thumbnail, scale)

    def add(self, number: int, image: np.ndarray) -> None:
        if number in self.wanted:
            scale = THUMB_HEIGHT / image.shape[0]
            size = (max(1, round(image.shape[1] * scale)), THUMB_HEIGHT)
            self.images[self.wanted[number]] = (cv2.resize(image, size, interpolation=cv2.INTER_AREA), scale)


def _colour(name: str):
    return LEFT if name.startswith("left_") else RIGHT if name.startswith("right_") else CENTRE


def _draw_person(tile: np.ndarray, xy: np.ndarray, score: np.ndarray, names, scale: float) -> None:
    index = {n: i for i, n in enumerate(names)}
    pts = xy * scale
    for a, b in COCO_BONES + EXTRA_BONES:
        if a in index and b in index:
            pa, pb = pts[index[a]], pts[index[b]]
            if np.isfinite(pa).all() and np.isfinite(pb).all():
                same_side = _colour(a) == _colour(b)
                cv2.line(tile, _px(pa), _px(pb), _colour(a) if same_side else CENTRE, 2, cv2.LINE_AA)
    for j, name in enumerate(names):
        if np.isfinite(pts[j]).all():
            cv2.circle(tile, _px(pts[j]), 3, _colour(name), -1 if score[j] >= MIN_SCORE else 1, cv2.LINE_AA)


def _px(p: np.ndarray) -> tuple[int, int]:
    return int(round(float(p[0]))), int(round(float(p[1])))


def _tile(thumb, scale, number, xy, score, names) -> np.ndarray:
    tile = thumb.copy()
    found = 0
    for p in range(xy.shape[0]):
        if np.isfinite(xy[p]).any():
            _draw_person(tile, xy[p], score[p], names, scale)
            found += 1
    label = f"{number}" if found else f"{number}: nobody"
    cv2.putText(tile, label, (6, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(tile, label, (6, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 1, cv2.LINE_AA)
    return tile


def write_contact_sheet(path: str | os.PathLike, thumbs: Thumbnails, frame_numbers: np.ndarray, xy: np.ndarray,
                        score: np.ndarray, joint_names, title: str = "") -> None:
    """Draw the collected thumbnails with their frames' people and write a PNG (atomically).

    Args:
        path: the ``.png`` to write.
        thumbs: the thumbnails collected while detecting.
        frame_numbers: ``(F,)`` frame numbers of ``xy``'s rows.
        xy: ``(F, P, J, 2)`` pixels of the original frames; NaN where missing.
        score: ``(F, P, J)`` confidences.
        joint_names: ``(J,)`` canonical names (the colours follow their ``left_``/``right_`` prefixes).
        title: a line written above the tiles (the source, what was found).
    """
    tiles = [_tile(img, scale, int(frame_numbers[p]), xy[p], score[p], joint_names)
             for p, (img, scale) in sorted(thumbs.images.items())]
    if not tiles:
        return
    width = max(t.shape[1] for t in tiles)
    columns = min(6 if width < THUMB_HEIGHT else 4, len(tiles))
    blank = np.zeros((THUMB_HEIGHT, width, 3), np.uint8)
    tiles = [cv2.copyMakeBorder(t, 0, 0, 0, width - t.shape[1], cv2.BORDER_CONSTANT) for t in tiles]
    tiles += [blank] * (-len(tiles) % columns)
    sheet = np.vstack([np.hstack(tiles[r:r + columns]) for r in range(0, len(tiles), columns)])
    if title:
        band = np.full((TITLE_HEIGHT, sheet.shape[1], 3), 32, np.uint8)
        cv2.putText(band, title, (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 1, cv2.LINE_AA)
        sheet = np.vstack([band, sheet])
    ok, data = cv2.imencode(".png", sheet)
    with atomic_path(path) as tmp:
        tmp.write_bytes(data.tobytes())

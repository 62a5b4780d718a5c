"""Several people in a frame: choose, per camera and frame, the person who is consistent across cameras.

Each person of each camera is paired, camera by camera, with the person that triangulates best with it; the
resulting set is consistent when its median reprojection error is small, and among consistent sets the most
confident wins (see :func:`choose_people`). Choosing by one camera's confidence or order alone would mix a
bystander in one view with the athlete in another. Without calibrated cameras the most confident person is
kept (:func:`capture.keypoints.readers.most_confident`, with a warning when that matters). The reading of
keypoint files is capture's; this choice needs triangulation, so it lives here and is handed to
:func:`capture.keypoints.read_tracks` as ``choose_people``. Vectorised over frames and joints; the loops run
over cameras and the few people per frame.
"""

from __future__ import annotations

import logging

import numpy as np

from capture.cameras.group import CameraGroup
from capture.keypoints.readers import most_confident
from triangulate.dlt import dlt_points
from triangulate.observations import prepare

log = logging.getLogger(__name__)

CONSISTENT_PX = 15.0  # median reprojection error below which a choice of people counts as one person


def _dlt(cameras: CameraGroup, xy: np.ndarray) -> np.ndarray:
    """``(C, N, 2)`` pixels -> ``(N, 3)`` points by the unweighted linear DLT; NaN with fewer than 2 views."""
    return dlt_points(cameras, prepare(cameras, xy), 2)


def _cost(cameras: CameraGroup, xy: np.ndarray) -> np.ndarray:
    """``(C, F, J, 2)`` one person per camera -> ``(F,)`` median reprojection error, px; inf if none."""
    c, f, j, _ = xy.shape
    X = _dlt(cameras, xy.reshape(c, f * j, 2))
    err = np.linalg.norm(cameras.project(X) - xy.reshape(c, f * j, 2), axis=-1).reshape(c, f, j)
    err = np.where(np.isfinite(err), err, np.inf).transpose(1, 0, 2).reshape(f, c * j)
    # the (lower) median of the finite errors: sorting puts inf last
    n = np.isfinite(err).sum(1)
    middle = np.take_along_axis(np.sort(err, axis=1), np.maximum((n - 1) // 2, 0)[:, None], axis=1)[:, 0]
    return np.where(n > 0, middle, np.inf)


def _hypothesis(cameras, xy, anchor: int, person: int) -> np.ndarray:
    """``(C, F)`` choice that starts from ``person`` of camera ``anchor`` and adds, per camera, the person that
    triangulates best with it (two-view median reprojection error)."""
    c, f, p = xy.shape[:3]
    frames = np.arange(f)
    chosen = np.zeros((c, f), dtype=int)
    chosen[anchor] = person
    for cam in range(c):
        if cam == anchor:
            continue
        pair = cameras.subset([anchor, cam])
        costs = np.stack([_cost(pair, np.stack([xy[anchor, :, person], xy[cam, :, q]])) for q in range(p)], 1)
        chosen[cam] = np.argmin(costs, axis=1)                         # inf never beats a finite cost
        chosen[cam] = np.where(np.isfinite(costs[frames, chosen[cam]]), chosen[cam], 0)
    return chosen


def choose_people(xy: np.ndarray, score: np.ndarray, cameras: CameraGroup | None = None) -> np.ndarray:
    """The person to keep per camera and frame.

    Every person of every camera proposes a hypothesis (:func:`_hypothesis`); a hypothesis is consistent when
    all its cameras triangulate with a median reprojection error within ``CONSISTENT_PX``. Per frame the
    consistent hypothesis with the highest total confidence wins (two real people are both consistent; the
    surer detection is the subject), else the one with the lowest error.

    Args:
        xy: ``(C, F, P, J, 2)`` pixels, NaN for missing keypoints and absent people.
        score: ``(C, F, P, J)`` confidences.
        cameras: the calibrated cameras in the same order, or None (keep the most confident person).

    Returns:
        ``(C, F)`` person indices into P.
    """
    c, f, p = score.shape[:3]
    if p == 1 or cameras is None or c < 2:
        return most_confident(xy, score, cameras)
    confidence = score.sum(-1)                                          # (C, F, P)
    frames, cams = np.arange(f), np.arange(c)[:, None]
    best, best_key = np.argmax(confidence, axis=2), np.full(f, -np.inf)
    present = np.isfinite(xy).all(-1).any(-1)                           # (C, F, P)
    for anchor in range(c):
        for person in range(p):
            chosen = _hypothesis(cameras, xy, anchor, person)
            err = _cost(cameras, xy[cams, frames[None], chosen])
            total = confidence[cams, frames[None], chosen].sum(0)
            # consistent hypotheses rank above all others by confidence; the rest by (negative) error
            key = np.where(err <= CONSISTENT_PX, 1e6 + total, np.where(np.isfinite(err), -err, -np.inf))
            # a hypothesis anchored on an absent person would drop the anchor camera and could win as
            # "consistent" only because one camera fewer disagrees
            better = (key > best_key) & present[anchor, :, person]
            best = np.where(better[None], chosen, best)
            best_key = np.where(better, key, best_key)
    return best

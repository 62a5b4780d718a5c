"""People over time: a backend's detections, frame by frame, into P person slots that keep their identity.

Each slot remembers the person's last pose. In each frame the backend gets the people kept in the previous frame
(a tracking backend looks there first); what it returns is matched to the slots by pose distance (Hungarian
assignment, gated at ``MATCH_GATE`` of the person's size), near-duplicates are merged, and people left over
fill empty slots, largest first: on the first frame and after a loss the largest person is taken, which in a
lab camera is the subject, not a bystander further away.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from capture.detect.backend import People, PoseBackend

log = logging.getLogger(__name__)

MATCH_GATE = 0.5       # a detection further than this x the person's size (median joint distance) is someone else
DUPLICATE = 0.1        # two detections closer than this x size are one person found twice


@dataclass(frozen=True, eq=False)
class PeopleTracks:
    """P person slots over F frames (J joints).

    Attributes:
        xy: ``(F, P, J, 2)`` pixels; NaN where a slot is empty or a joint missing.
        score: ``(F, P, J)`` joint confidences; 0 where missing.
        person_score: ``(F, P)`` the backend's confidence that it is a person; 0 where empty.
    """

    xy: np.ndarray
    score: np.ndarray
    person_score: np.ndarray


def pose_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Median joint distance of two ``(J, 2)`` poses, pixels (inf if they share no joint)."""
    d = np.linalg.norm(a - b, axis=-1)
    d = d[np.isfinite(d)]
    return float(np.median(d)) if d.size else np.inf


def merge_duplicates(people: People) -> People:
    """Drop people whose pose nearly coincides with a more confident one's (found twice by two regions)."""
    if len(people) < 2:
        return people
    order = np.argsort(-people.person_score, kind="stable")
    sizes = people.size_px()
    kept: list[int] = []
    for p in order:
        if all(not pose_distance(people.xy[p], people.xy[k]) < DUPLICATE * np.nanmax([sizes[p], sizes[k]])
               for k in kept):
            kept.append(p)
    return people.take(np.array(sorted(kept), dtype=int))


def _assign(last: list[People | None], found: People) -> list[int | None]:
    """For each slot, the index into ``found`` it continues with (or None): matched slots first, then the
    unmatched people fill empty slots, largest first."""
    slots, n = len(last), len(found)
    cost = np.full((slots, n), np.inf)
    for s, prev in enumerate(last):
        if prev is not None:
            size = prev.size_px()[0]
            for p in range(n):
                d = pose_distance(prev.xy[0], found.xy[p])
                if d < MATCH_GATE * size:
                    cost[s, p] = d / size
    chosen: list[int | None] = [None] * slots
    if n and np.isfinite(cost).any():
        rows, cols = linear_sum_assignment(np.where(np.isfinite(cost), cost, 1e6))
        for r, c in zip(rows, cols):
            if np.isfinite(cost[r, c]):
                chosen[r] = int(c)
    taken = {c for c in chosen if c is not None}
    spare = [p for p in np.argsort(-np.nan_to_num(found.size_px(), nan=0.0), kind="stable") if p not in taken]
    for s in range(slots):
        if chosen[s] is None and spare and last[s] is None:
            chosen[s] = int(spare.pop(0))
    for s in range(slots):          # a lost slot takes a leftover person only once no empty slot is left
        if chosen[s] is None and spare:
            chosen[s] = int(spare.pop(0))
    return chosen


def track_people(frames: Iterable[tuple[int, np.ndarray]], backend: PoseBackend, people: int,
                 on_frame: Callable[[int, np.ndarray], None] | None = None,
                 times_s: Sequence[float] | None = None) -> PeopleTracks:
    """Run ``backend`` over ``frames`` and keep ``people`` persons, each in its own slot over time.

    Args:
        frames: ``(frame number, (H, W, 3) BGR image)`` pairs in time order (a :class:`~capture.footage.Footage`).
        backend: a :class:`~capture.detect.backend.PoseBackend`.
        people: slots to keep (P >= 1).
        on_frame: called after each frame with (frame number, image): progress, thumbnails.
        times_s: each frame's time, seconds, for the backend (default: frame number / 30).

    Returns:
        :class:`PeopleTracks` with one row per frame given.
    """
    j = len(backend.joint_names)
    last: list[People | None] = [None] * people      # each slot's latest pose, however long ago
    previous: People | None = None                   # the people kept in the previous frame, for tracking
    rows_xy, rows_score, rows_person = [], [], []
    for k, (number, image) in enumerate(frames):
        time_s = float(times_s[k]) if times_s is not None else number / 30.0
        found = merge_duplicates(backend.detect(image, previous, people, time_s))
        chosen = _assign(last, found)
        xy = np.full((people, j, 2), np.nan)
        score = np.zeros((people, j))
        person = np.zeros(people)
        kept = []
        for s, p in enumerate(chosen):
            if p is None:
                continue
            row = found.take(np.array([p]))
            last[s] = row
            kept.append(row)
            xy[s], score[s], person[s] = row.xy[0], row.score[0], row.person_score[0]
        previous = People.stack(kept, j) if kept else None
        rows_xy.append(xy)
        rows_score.append(score)
        rows_person.append(person)
        if on_frame is not None:
            on_frame(number, image)
    if not rows_xy:
        return PeopleTracks(np.zeros((0, people, j, 2)), np.zeros((0, people, j)), np.zeros((0, people)))
    return PeopleTracks(np.stack(rows_xy), np.stack(rows_score), np.stack(rows_person))

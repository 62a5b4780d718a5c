"""One camera's raw detections, before cameras are aligned and a person is chosen per frame."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from base.errors import InputError
from capture.keypoints.layouts import KeypointLayout, layout_for_size

#: Frame numbers must be below this: ten million frames is 46 hours at 60 fps. Readers turn frame numbers into
#: rows of dense arrays, so an unchecked number (one frame numbered 3 000 000) sized an array of gigabytes.
MAX_FRAME_NUMBER = 10_000_000
#: A file's frames may spread over at most this many times as many rows as it has frames, plus
#: :data:`SPAN_SLACK` (a detector run on every 64th frame still fits; one stray number does not).
MAX_SPREAD, SPAN_SLACK = 64, 100_000


def check_frames(frames, source) -> np.ndarray:
    """``frames`` as int64 if they are finite whole numbers in ``[0, MAX_FRAME_NUMBER)`` that do not spread over
    far more rows than there are frames; InputError naming ``source`` and the first bad number otherwise."""
    values = np.asarray(frames) if not isinstance(frames, list) else np.array(frames, dtype=object)
    if values.dtype == object:   # Python ints, possibly beyond int64 (an image id of 10**400)
        big = [v for v in values if not isinstance(v, (int, np.integer)) or not 0 <= v < MAX_FRAME_NUMBER]
        if big:
            raise InputError(f"frame number {str(big[0])[:20]} is not a whole number in [0, {MAX_FRAME_NUMBER:,}) "
                             "(the limit of mitori's readers)", source)
        values = values.astype(np.int64)
    if values.dtype.kind not in "iuf" or values.ndim != 1:
        raise InputError(f"frame numbers must be a list of integers, got {values.dtype} of shape {values.shape}",
                         source)
    if values.size == 0:
        return values.astype(np.int64)
    as_float = values.astype(float)
    bad = ~np.isfinite(as_float) | (as_float < 0) | (as_float >= MAX_FRAME_NUMBER) | (as_float != np.round(as_float))
    if bad.any():
        raise InputError(f"frame number {values[bad.argmax()]!r} is not a whole number in [0, {MAX_FRAME_NUMBER:,}) "
                         "(the limit of mitori's readers)", source)
    out = values.astype(np.int64)
    check_span(int(out.min()), int(out.max()), out.size, source)
    return out


def check_span(first: int, last: int, count: int, source) -> None:
    """Refuse frames ``first..last`` (``count`` of them) that would size a mostly empty array."""
    if last - first + 1 > MAX_SPREAD * count + SPAN_SLACK:
        raise InputError(f"frame numbers run from {first} to {last} but there are only {count} frames: a stray "
                         f"frame number? (at most {MAX_SPREAD} rows per frame plus {SPAN_SLACK:,} are allowed)", source)


@dataclass(frozen=True, eq=False)
class Detections:
    """Every person a detector found in one camera's frames.

    Attributes:
        xy: ``(F, P, J, 2)`` pixels; NaN marks a missing keypoint or an absent person (P is the most people in
            any frame; frames with fewer are NaN-padded).
        score: ``(F, P, J)`` confidences in [0, 1]; 0 where missing.
        frames: ``(F,)`` frame numbers, strictly increasing (gaps are frames the file did not have).
        joint_names: ``(J,)`` canonical names.
        source: the file or folder read, for messages.
    """

    xy: np.ndarray
    score: np.ndarray
    frames: np.ndarray
    joint_names: tuple[str, ...]
    source: str

    def __post_init__(self):
        f, p, j = self.score.shape
        if self.xy.shape != (f, p, j, 2) or self.frames.shape != (f,) or len(self.joint_names) != j:
            raise ValueError(f"{self.source}: inconsistent detection arrays {self.xy.shape}, {self.score.shape}")
        check_frames(self.frames, self.source)
        if f and np.any(np.diff(self.frames) <= 0):
            raise InputError("frame numbers are not strictly increasing (a frame appears twice?)", self.source)


def frame_number(text: str, source) -> int:
    """The last run of digits in ``text`` (``video_000000000012_keypoints`` -> 12); InputError if none."""
    found = re.findall(r"\d+", str(text))
    if not found:
        raise InputError(f"cannot find a frame number in {str(text)!r}", source)
    if len(found[-1]) > 12 or int(found[-1]) >= MAX_FRAME_NUMBER:
        raise InputError(f"frame number {found[-1][:20]} in {str(text)[:60]!r} is not below {MAX_FRAME_NUMBER:,} "
                         "(the limit of mitori's readers)", source)
    return int(found[-1])


def keypoint_rows(values, layout: KeypointLayout | str | None, where: str, source):
    """A flat ``[x, y, c, x, y, c, ...]`` list -> ``(K, 3)`` float array and its layout.

    Raises:
        InputError: not a list of numbers, length not a multiple of 3, or not the layout's size (names ``where``).
    """
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{where}: keypoints must be a list of numbers", source) from None
    if arr.ndim != 1 or arr.size % 3:
        raise InputError(f"{where}: expected a flat list of (x, y, confidence) triples, got {arr.size} values "
                         f"of shape {arr.shape}", source)
    try:
        resolved = layout_for_size(arr.size // 3, layout)
    except ValueError as exc:
        raise InputError(f"{where}: {exc}", source) from None
    return arr.reshape(-1, 3), resolved


def pack(people: dict[int, list[np.ndarray]], layout: KeypointLayout, joints, source,
         zero_score_missing: bool = True) -> Detections:
    """``{frame number: [(K, 3) rows per person]}`` -> :class:`Detections` with the chosen ``joints``.

    A keypoint is missing when its confidence is 0 (``zero_score_missing``) or not finite, or its x or y is
    not finite; confidences are clipped into [0, 1].
    """
    names = layout.output_joints(joints)
    idx = layout.indices(names)
    frames = check_frames(sorted(people) if people else np.zeros(0, np.int64), source)
    n_people = max((len(v) for v in people.values()), default=0)
    xy = np.full((len(frames), max(n_people, 1), len(names), 2), np.nan)
    score = np.zeros(xy.shape[:3])
    for f, number in enumerate(frames):
        for p, rows in enumerate(people[number]):
            rows = rows[idx]
            ok = np.isfinite(rows).all(-1) & ((rows[:, 2] > 0) if zero_score_missing else True)
            xy[f, p, ok] = rows[ok, :2]
            score[f, p, ok] = np.clip(rows[ok, 2], 0.0, 1.0)
    return Detections(xy, score, frames, names, str(source))


def json_files(folder: Path) -> list[Path]:
    """The ``*.json`` files of ``folder``; FileNotFoundError / InputError if it is missing or has none."""
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: keypoint folder not found")
    files = [p for p in folder.iterdir() if p.suffix.lower() == ".json" and p.is_file()]
    if not files:
        raise InputError("no .json keypoint files in this folder", folder)
    return files

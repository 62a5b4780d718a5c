"""The detector backend interface: one image in, the people found in it out.

A backend is any object with ``name``, ``joint_names`` and ``detect(image, tracked, wanted)`` (see
:class:`PoseBackend`); everything else (choosing people consistently over time, keeping left and right
consistent, writing keypoint files and contact sheets) is done by :mod:`capture.detect` around it. A backend
that tracks (BlazePose: it crops the next frame around the last pose) uses ``tracked``; one that detects every
frame from scratch ignores it. ``docs/detection.md`` shows a minimal backend for an ONNX model.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from base.errors import ShapeError


@dataclass(frozen=True, eq=False)
class People:
    """The people a backend found in one image (P people, J joints).

    Attributes:
        xy: ``(P, J, 2)`` pixels of the image given to the backend (OpenCV convention: the centre of the top-left
            pixel is (0, 0)); NaN for a joint not found.
        score: ``(P, J)`` joint confidences in [0, 1]; 0 where not found.
        person_score: ``(P,)`` confidence that each is a person, in [0, 1].
        roi: ``(P, 4)`` where the backend would look for each person in the next frame: centre x, centre y,
            side (pixels) and rotation (radians, clockwise in the image) of a square; NaN rows when the
            backend does not track.
        state: ``(P, S)`` the backend's own per-person numbers carried to the next frame with ``tracked``
            (BlazePose: its smoothing filter); ``(P, 0)`` when it keeps none.
    """

    xy: np.ndarray
    score: np.ndarray
    person_score: np.ndarray
    roi: np.ndarray
    state: np.ndarray | None = None

    def __post_init__(self):
        if self.state is None:
            object.__setattr__(self, "state", np.zeros((len(self.person_score), 0)))
        p, j = self.score.shape if self.score.ndim == 2 else (-1, -1)
        if self.score.ndim != 2:
            raise ShapeError("score", "(P, J)", self.score.shape)
        for name, arr, shape in (("xy", self.xy, (p, j, 2)), ("person_score", self.person_score, (p,)),
                                 ("roi", self.roi, (p, 4)), ("state", self.state, (p, self.state.shape[-1]))):
            if arr.shape != shape:
                raise ShapeError(name, str(shape), arr.shape)

    def __len__(self) -> int:
        return len(self.person_score)

    @classmethod
    def none(cls, joints: int) -> People:
        """No people: arrays with P = 0."""
        return cls(np.zeros((0, joints, 2)), np.zeros((0, joints)), np.zeros(0), np.zeros((0, 4)))

    @classmethod
    def stack(cls, rows: list[People], joints: int) -> People:
        """Concatenate the people of several results."""
        if not rows:
            return cls.none(joints)
        if len({r.state.shape[-1] for r in rows}) > 1:
            rows = [People(r.xy, r.score, r.person_score, r.roi) for r in rows]     # mixed states: drop them
        return cls(*(np.concatenate([getattr(r, k) for r in rows]) for k in ("xy", "score", "person_score", "roi",
                                                                             "state")))

    def take(self, index) -> People:
        """The people at ``index`` (an index array or a boolean mask over P)."""
        return People(self.xy[index], self.score[index], self.person_score[index], self.roi[index],
                      self.state[index])

    def size_px(self) -> np.ndarray:
        """``(P,)`` a person's size in pixels: the diagonal of the box around the found joints (NaN if none)."""
        out = np.full(len(self), np.nan)
        for p, joints in enumerate(self.xy):
            seen = joints[np.isfinite(joints).all(-1)]
            if len(seen):
                out[p] = np.linalg.norm(seen.max(0) - seen.min(0))
        return out


@runtime_checkable
class PoseBackend(Protocol):
    """A 2D pose detector.

    Attributes:
        name: a short name recorded in outputs (``"blazepose_full"``).
        joint_names: ``(J,)`` canonical joint names (:mod:`capture.keypoints.layouts`), in the order of
            ``People.xy``'s joint axis.
    """

    name: str
    joint_names: tuple[str, ...]

    def detect(self, image: np.ndarray, tracked: People | None, wanted: int, time_s: float) -> People:
        """Find people in one frame.

        Args:
            image: ``(H, W, 3)`` uint8 BGR (read-only; copy before changing it).
            tracked: the people kept in the previous frame (their ``roi`` and ``state`` as this backend returned
                them), or None at the start and after every person was lost. A tracking backend looks there first.
            wanted: how many people the caller keeps. A backend may return more or fewer; the caller chooses.
            time_s: the frame's time, seconds (increasing; for backends that filter over time).

        Returns:
            The people found, in any order.
        """
        ...

"""Stage 4's types: the clicks a user gives (``Clicks``) and the answer (``MatchResult``); the fitted cameras live
in :mod:`match.cameras` (re-exported here).

Pixels follow OpenCV's convention: the centre of the top-left pixel is (0, 0), x right, y down.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass

import numpy as np

from base.arrays import Axes, frozen_array
from base.errors import InputError
from base.joints import LIMB_JOINTS, mirror_name
from match.cameras import PerspectiveCamera, WeakPerspectiveCamera

__all__ = ["Clicks", "MatchResult", "PerspectiveCamera", "RunnerUp", "WeakPerspectiveCamera"]


@dataclass(frozen=True, eq=False)
class Clicks:
    """Joints a user clicked in one broadcast frame.

    Attributes:
        joint_names: ``(K,)`` unique canonical names, each in ``LIMB_JOINTS``.
        xy: ``(K, 2)`` clicked positions, pixels (OpenCV convention).
        image_wh: ``(2,)`` image width and height, pixels.
        confidence: ``(K,)`` positive weights, default 1; a part's weight is the lower of its two joints'.
        frame: the broadcast frame number the clicks belong to.
        focal_px: the camera's focal length when known (the annotation file's ``focal_px``), pixels; else None.

    Raises:
        InputError: unknown or repeated names, NaN or out-of-image positions, non-positive confidences or focal.
    """

    joint_names: tuple[str, ...]
    xy: np.ndarray
    image_wh: np.ndarray
    confidence: np.ndarray | None = None
    frame: int = 0
    focal_px: float | None = None

    def __post_init__(self):
        names = tuple(str(n) for n in self.joint_names)
        k = len(names)
        conf = np.ones(k) if self.confidence is None else self.confidence
        object.__setattr__(self, "joint_names", names)
        object.__setattr__(self, "xy", frozen_array(self.xy, "Clicks.xy", (k, 2)))
        object.__setattr__(self, "confidence", frozen_array(conf, "Clicks.confidence", (k,)))
        object.__setattr__(self, "image_wh", frozen_array(self.image_wh, "Clicks.image_wh", (2,)))
        object.__setattr__(self, "frame", int(self.frame))
        if self.focal_px is not None:
            if not (np.isfinite(self.focal_px) and self.focal_px > 0):
                raise InputError(f"clicks: focal_px must be a positive number of pixels, got {self.focal_px}")
            object.__setattr__(self, "focal_px", float(self.focal_px))
        self._validate()

    def _validate(self) -> None:
        for name in self.joint_names:
            if name not in LIMB_JOINTS:
                close = difflib.get_close_matches(name, LIMB_JOINTS, n=1)
                hint = f"; did you mean {close[0]!r}?" if close else f"; clickable joints are {list(LIMB_JOINTS)}"
                raise InputError(f"clicks: unknown joint {name!r}{hint}")
        if len(set(self.joint_names)) != len(self.joint_names):
            raise InputError(f"clicks: a joint is clicked twice in {list(self.joint_names)}")
        w, h = self.image_wh
        if not (np.isfinite(self.image_wh).all() and w > 0 and h > 0):
            raise InputError(f"clicks: image_wh must be two positive sizes in pixels, got {self.image_wh.tolist()}")
        for name, (x, y), c in zip(self.joint_names, self.xy, self.confidence):
            if not (np.isfinite(x) and np.isfinite(y)):
                raise InputError(f"clicks: {name} position is NaN or infinite; leave an unclicked joint out")
            # OpenCV convention: pixel centres are integers, so the image spans [-0.5, w - 0.5].
            if not (-0.5 <= x <= w - 0.5 and -0.5 <= y <= h - 0.5):
                raise InputError(f"clicks: {name} at ({x:g}, {y:g}) px is outside the {w:g}x{h:g} image")
            if not (np.isfinite(c) and c > 0):
                raise InputError(f"clicks: {name} confidence must be positive, got {c}")

    @classmethod
    def from_dict(cls, clicks: dict, image_wh, frame: int = 0, confidence: dict | None = None) -> "Clicks":
        """``{"left_shoulder": (x, y), ...}`` pixels -> ``Clicks``; ``confidence`` maps names to weights."""
        names = tuple(clicks)
        xy = np.array([clicks[n] for n in names], dtype=float).reshape(len(names), -1)
        if xy.shape[1] != 2:
            raise InputError(f"clicks: each position must be (x, y) pixels, got {xy.shape[1]} values")
        conf = None if confidence is None else [float(confidence.get(n, 1.0)) for n in names]
        return cls(names, xy, image_wh, conf, frame)

    def __len__(self) -> int:
        return len(self.joint_names)

    def swapped(self) -> "Clicks":
        """The same clicks with every left/right label exchanged (a mislabelled frame's other reading)."""
        return Clicks(tuple(mirror_name(n) for n in self.joint_names), self.xy, self.image_wh, self.confidence,
                      self.frame, self.focal_px)


@dataclass(frozen=True)
class RunnerUp:
    """The best rival of a choice: the lowest score more than ``AMBIGUITY_WINDOW`` frames away (or in another motion).

    Attributes:
        motion: its motion's name; teaching_frame: its original frame index; library_index: its library row.
        score: its score, pixels; ratio: ``score / chosen score`` (>= 1; inf when the choice scores 0).
    """

    motion: str
    teaching_frame: int
    library_index: int
    score: float
    ratio: float

    def to_dict(self) -> dict:
        return {k: _json_safe(getattr(self, k)) for k in self.__dataclass_fields__}


@dataclass(frozen=True, eq=False)
class MatchResult:
    """The teaching frame that best explains a broadcast frame's clicks. Falsy when no frame could be fitted.

    Attributes:
        ok: False when every teaching frame failed; ``reason`` then says why.
        reason: ``""`` when ok.
        motion: chosen motion's name (``""`` when failed).
        teaching_frame: chosen frame's original index in its motion (-1 when failed).
        library_index: chosen row of the library (-1 when failed).
        score: the chosen row's smoothed score (the score itself for viterbi), pixels (inf when failed).
        scores: ``(N,)`` each library row's score (``[match] score``: the paper's ``e_n = sum_k e'_k``, or
            ``rss``), pixels; inf for failed or unevaluated frames.
        smoothed_scores: ``(N,)`` ``scores`` after ``[match] smoothing`` (3-tap: the paper's ``e_w``; otherwise
            ``scores`` itself), pixels.
        frame_reasons: ``(N,)`` why a teaching frame has no score (``""`` when it has one).
        part_names: ``(P,)`` the parts used.
        part_residuals_px: ``(P,)`` ``e'_k`` at the chosen frame, RMS pixels.
        camera: fitted camera at the chosen frame (None when failed).
        mirrored: True when the depth-flipped start won at the chosen frame.
        swapped: True when the left/right-swapped reading of the clicks won at the chosen frame.
        joint_names: ``(J,)`` the library's joint names.
        joints3d: ``(J, 3)`` chosen pose, teaching coordinates, metres.
        joints2d: ``(J, 2)`` chosen pose reprojected with ``camera``, pixels.
        joints_cam: ``(J, 3)`` chosen pose in camera axes, metres (``R @ X`` for weak perspective, ``R @ X + t``
            for perspective).
        ambiguity: ``runner_up.score / score`` (>= 1; near 1: another pose explains the clicks as well; inf if none).
        mirror_ambiguity: the other depth-flip solution's ``error_px`` over the chosen one's at the chosen frame
            (near 1: the depth flip cannot be told apart; inf when both starts reached the same solution).
        runner_up: the best rival, or None.
        residual, smoothing: the settings used (smoothing as applied: ``"viterbi"`` for a clip matched jointly);
            query_frame: the clicked (broadcast) frame, ``Clicks.frame``; clip: the annotation's clip id.
        index_used: True when a shortlist (the cascade's cheap fits of every row, or the similarity index) chose
            which rows the full fit saw; rows_scored: how many library rows the full fit saw (all of them without
            a shortlist).
        segment_scales: when the choice was re-ranked (``[match] rerank``), the length scale of each limb segment
            that fitted the clicked person best (``{"thigh": 1.06, ...}``; ``score`` is then the re-ranked fit's);
            else None.
    """

    ok: bool
    reason: str
    motion: str
    teaching_frame: int
    library_index: int
    score: float
    scores: np.ndarray
    smoothed_scores: np.ndarray
    frame_reasons: tuple[str, ...]
    part_names: tuple[str, ...]
    part_residuals_px: np.ndarray
    camera: WeakPerspectiveCamera | PerspectiveCamera | None
    mirrored: bool
    swapped: bool
    joint_names: tuple[str, ...]
    joints3d: np.ndarray
    joints2d: np.ndarray
    joints_cam: np.ndarray
    ambiguity: float
    mirror_ambiguity: float
    runner_up: RunnerUp | None
    residual: str
    smoothing: str
    query_frame: int
    clip: str = ""
    index_used: bool = False
    rows_scored: int = 0
    segment_scales: dict | None = None

    def __post_init__(self):
        axes = Axes(N=len(self.frame_reasons), P=len(self.part_names), J=len(self.joint_names))
        for name, shape in (("scores", ("N",)), ("smoothed_scores", ("N",)), ("part_residuals_px", ("P",)),
                            ("joints3d", ("J", 3)), ("joints2d", ("J", 2)), ("joints_cam", ("J", 3))):
            object.__setattr__(self, name, axes.frozen(getattr(self, name), f"MatchResult.{name}", shape))

    def __bool__(self) -> bool:
        return self.ok

    def to_dict(self) -> dict:
        """JSON-safe dict of every attribute: arrays become lists, inf and NaN become None."""
        out = {}
        for name in self.__dataclass_fields__:
            value = getattr(self, name)
            out[name] = value.to_dict() if hasattr(value, "to_dict") else _json_safe(value)
        return out

    def to_entry(self, curves: bool = True) -> dict:
        """The results-file entry (format version 2, see :mod:`match.run`): ``{"clip", "query_frame", "motion",
        "teaching_frame", "score", "camera", "joints3d": {name: [x, y, z]}, "runner_up", ...}`` (``query_frame``
        is the annotated frame; joints in metres, teaching coordinates); ``curves`` adds ``scores`` and
        ``smoothed_scores`` over all library rows."""
        named = lambda arr: {n: _json_safe(v) for n, v in zip(self.joint_names, arr)}  # noqa: E731
        entry = {"clip": self.clip, "query_frame": self.query_frame, "ok": self.ok, "reason": self.reason,
                 "motion": self.motion if self.ok else None,
                 "teaching_frame": self.teaching_frame if self.ok else None,
                 "library_index": self.library_index if self.ok else None, "score": _json_safe(self.score),
                 "camera": None if self.camera is None else self.camera.to_dict(),
                 "joints3d": named(self.joints3d), "joints2d": named(self.joints2d),
                 "joints_cam": named(self.joints_cam),
                 "runner_up": None if self.runner_up is None else self.runner_up.to_dict(),
                 "ambiguity": _json_safe(self.ambiguity), "mirror_ambiguity": _json_safe(self.mirror_ambiguity),
                 "mirrored": self.mirrored, "swapped": self.swapped,
                 "part_residuals_px": dict(zip(self.part_names, _json_safe(self.part_residuals_px))),
                 "residual": self.residual, "smoothing": self.smoothing, "index_used": self.index_used,
                 "rows_scored": self.rows_scored, "segment_scales": self.segment_scales}
        if curves:
            entry.update(scores=_json_safe(self.scores), smoothed_scores=_json_safe(self.smoothed_scores))
        return entry


def _json_safe(value):
    """Numbers, arrays and tuples -> JSON values; non-finite floats -> None."""
    if isinstance(value, np.ndarray):
        return _json_safe(value.tolist())
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if np.isfinite(value) else None
    return value

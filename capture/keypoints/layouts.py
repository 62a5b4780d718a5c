"""Keypoint layouts of common 2D detectors, mapped onto mitori's canonical joint names.

Canonical names are COCO's 17 (:data:`base.joints.COCO17`) plus the extras of :data:`base.joints.EXTRA_JOINTS`
(``neck``, ``pelvis``, ``head_top``, feet). A layout lists, for each index of a detector's keypoint array, its canonical
name, or ``None`` for a keypoint mitori has no name for.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from base.joints import CANONICAL_ORDER, COCO17

_FEET = ("left_big_toe", "left_small_toe", "left_heel", "right_big_toe", "right_small_toe", "right_heel")


@dataclass(frozen=True)
class KeypointLayout:
    """A detector's keypoint order. ``joints[i]`` is the canonical name of keypoint ``i`` (or None)."""

    name: str
    joints: tuple[str | None, ...]

    def __post_init__(self):
        named = [j for j in self.joints if j is not None]
        if len(set(named)) != len(named):
            raise ValueError(f"layout {self.name}: a joint name is used twice")

    @property
    def size(self) -> int:
        return len(self.joints)

    def output_joints(self, joints=None) -> tuple[str, ...]:
        """The joints a reader returns: ``joints`` if given (each must be in the layout), else all named ones
        in canonical order (COCO-17 first)."""
        have = set(j for j in self.joints if j is not None)
        if joints is None:
            return tuple(j for j in CANONICAL_ORDER if j in have)
        missing = [j for j in joints if j not in have]
        if missing:
            raise ValueError(f"layout {self.name} has no joints {missing}; it has {sorted(have)}")
        return tuple(joints)

    def indices(self, joints) -> list[int]:
        """Keypoint indices of ``joints`` in this layout."""
        return [self.joints.index(j) for j in joints]


BODY_25 = KeypointLayout("BODY_25", (
    "nose", "neck", "right_shoulder", "right_elbow", "right_wrist", "left_shoulder", "left_elbow", "left_wrist",
    "pelvis", "right_hip", "right_knee", "right_ankle", "left_hip", "left_knee", "left_ankle",
    "right_eye", "left_eye", "right_ear", "left_ear",
    "left_big_toe", "left_small_toe", "left_heel", "right_big_toe", "right_small_toe", "right_heel"))

BODY_25B = KeypointLayout("BODY_25B", COCO17 + ("neck", "head_top") + _FEET)  # 17 = upper neck

COCO_18 = KeypointLayout("COCO_18", (
    "nose", "neck", "right_shoulder", "right_elbow", "right_wrist", "left_shoulder", "left_elbow", "left_wrist",
    "right_hip", "right_knee", "right_ankle", "left_hip", "left_knee", "left_ankle",
    "right_eye", "left_eye", "right_ear", "left_ear"))

COCO_17 = KeypointLayout("COCO_17", COCO17)

HALPE_26 = KeypointLayout("HALPE_26", COCO17 + (
    "head_top", "neck", "pelvis", "left_big_toe", "right_big_toe", "left_small_toe", "right_small_toe",
    "left_heel", "right_heel"))

# MediaPipe BlazePose's 33 landmarks ("left" is the person's left). Its foot index, the tip of the foot, is
# named big toe, as Pose2Sim does; the knuckles and face points beyond COCO keep descriptive names.
BLAZEPOSE_33 = KeypointLayout("BLAZEPOSE_33", (
    "nose", "left_eye_inner", "left_eye", "left_eye_outer", "right_eye_inner", "right_eye", "right_eye_outer",
    "left_ear", "right_ear", "left_mouth", "right_mouth", "left_shoulder", "right_shoulder", "left_elbow",
    "right_elbow", "left_wrist", "right_wrist", "left_pinky_knuckle", "right_pinky_knuckle", "left_index_knuckle",
    "right_index_knuckle", "left_thumb_knuckle", "right_thumb_knuckle", "left_hip", "right_hip", "left_knee",
    "right_knee", "left_ankle", "right_ankle", "left_heel", "right_heel", "left_big_toe", "right_big_toe"))

LAYOUTS: dict[str, KeypointLayout] = {layout.name: layout for layout in (BODY_25, BODY_25B, COCO_18, COCO_17, HALPE_26,
                                                                          BLAZEPOSE_33)}

# When a file does not say, the keypoint count decides; 25 means OpenPose's default model, BODY_25.
_BY_SIZE = {25: BODY_25, 18: COCO_18, 17: COCO_17, 26: HALPE_26}


def _key(name: str) -> str:
    return re.sub(r"[^a-z0-9]", "", name.lower())


def get_layout(name: str | KeypointLayout) -> KeypointLayout:
    """The layout called ``name`` (case and separators ignored: ``body25b``, ``COCO-17``); ValueError otherwise."""
    if isinstance(name, KeypointLayout):
        return name
    for layout in LAYOUTS.values():
        if _key(layout.name) == _key(str(name)):
            return layout
    raise ValueError(f"unknown keypoint layout {name!r}; known layouts: {', '.join(LAYOUTS)}")


def layout_for_size(size: int, name: str | KeypointLayout | None = None) -> KeypointLayout:
    """``name``'s layout (checking it has ``size`` keypoints), or the default layout of that size.

    Raises:
        ValueError: the named layout has another size, or no layout has ``size`` keypoints.
    """
    if name is not None:
        layout = get_layout(name)
        if layout.size != size:
            raise ValueError(f"layout {layout.name} has {layout.size} keypoints, the file has {size}")
        return layout
    if size not in _BY_SIZE:
        raise ValueError(f"no known layout has {size} keypoints (known: "
                         f"{', '.join(f'{n} ({known.size})' for n, known in LAYOUTS.items())})")
    return _BY_SIZE[size]


#: Layouts with the same keypoint count, which the count cannot tell apart: :func:`tell_apart` decides by the data.
SAME_SIZE: dict[int, tuple[KeypointLayout, ...]] = {25: (BODY_25, BODY_25B)}

_FACE = ("nose", "left_eye", "right_eye", "left_ear", "right_ear")
FACE_RATIO_MAX = 0.25    # the right layout's face points spread at most this share of the body's spread
FACE_RATIO_GAP = 2.0     # ... and at least this many times less than under any other candidate


def face_spread_ratio(xy: np.ndarray, layout: KeypointLayout) -> float:
    """How tightly ``layout``'s face keypoints cluster, relative to the whole body, under that reading.

    Args:
        xy: ``(N, K, 2)`` raw keypoints in the file's order (N people-frames), NaN where missing.
        layout: a reading of those K indices.

    Returns:
        The median over people-frames (with at least 2 face points and 6 in all) of the RMS distance of the face
        points to their centroid over that of every point to theirs; NaN when no people-frame qualifies.
        The right reading gives ~0.05 (a head within a body); a wrong one spreads its "face" over the limbs.
    """
    face = [layout.joints.index(j) for j in _FACE if j in layout.joints]
    pts = np.asarray(xy, dtype=float)
    seen = np.isfinite(pts).all(-1)                                              # (N, K)
    ok = (seen[:, face].sum(1) >= 2) & (seen.sum(1) >= 6)
    if not ok.any():
        return float("nan")

    def rms_spread(p: np.ndarray, s: np.ndarray) -> np.ndarray:
        centre = np.nansum(np.where(s[..., None], p, 0), 1) / s.sum(1)[:, None]
        d2 = np.where(s, ((p - centre[:, None]) ** 2).sum(-1), 0)
        return np.sqrt(d2.sum(1) / s.sum(1))

    ratio = rms_spread(pts[ok][:, face], seen[ok][:, face]) / np.maximum(rms_spread(pts[ok], seen[ok]), 1e-9)
    return float(np.median(ratio))


def tell_apart(xy: np.ndarray, candidates: tuple[KeypointLayout, ...], source) -> KeypointLayout:
    """The candidate layout whose face keypoints cluster like a head (see :func:`face_spread_ratio`).

    Raises:
        ValueError: the data cannot tell them apart (too few keypoints seen, or no reading clearly right); the
            message names ``source`` and every candidate, and says how to choose.
    """
    ratios = {layout.name: face_spread_ratio(xy, layout) for layout in candidates}
    ranked = sorted(ratios.items(), key=lambda kv: (not np.isfinite(kv[1]), kv[1]))
    best, value = ranked[0]
    rest = [v for _, v in ranked[1:]]
    if np.isfinite(value) and value <= FACE_RATIO_MAX and all(v >= FACE_RATIO_GAP * value for v in rest):
        return get_layout(best)
    names = " or ".join(layout.name for layout in candidates)
    shown = ", ".join(f"{k} {v:.2f}" for k, v in ratios.items())
    raise ValueError(f"{source}: {len(candidates[0].joints)} keypoints per person could be {names}, and the data "
                     f"does not tell them apart (face spread / body spread: {shown}; the right reading is under "
                     f"{FACE_RATIO_MAX}); give the layout (layout = \"{candidates[0].name}\" or --layout)")

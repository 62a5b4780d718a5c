"""Left/right swaps in one camera, found and undone from the other cameras' view of the same joints.

Detectors mirror a person's labels for stretches of frames in one camera (BlazePose on the Pose2Sim demo's
cam02; OpenPose now and then). Triangulated as they are, the swapped observations pull every limb joint towards
the body's midline, or the robust gate drops them. With three or more cameras the others say which labelling a
camera's frame has: for each camera ``c``, the joints are triangulated from the other cameras and projected into
``c``; per frame and per group of left/right pairs (the face; arms and legs, which detectors mirror together),
the labels are swapped when the mirrored labelling lies closer to those projections by a clear margin:

    sum over the group's joints of min(d_swapped, cap)  <  SWAP_MARGIN x  sum of min(d_as_detected, cap),

with ``cap`` = ``CAP_MEDIANS`` x the camera's median distance (at least ``MIN_CAP_PX``), so a single wild joint
cannot decide, and at least ``MIN_PAIRS`` pairs compared. Cameras are checked in order and each fix is used by
the next camera's check; two rounds, the second triangulating again only the frames a fix changed (the others'
projections are kept). With two cameras nothing can say which of them swapped: left alone.

The face needs one more rule. Left and right eye lie close together, so cameras that see the face from the side
barely tell them apart: only a camera facing the subject and the one behind it do. Where one of that pair has
the face mirrored, the face triangulated for the other follows it, and both faces look mirrored to the test
above ("fixing" the first made both wrong). So where two cameras' faces are doubted in one frame at the start
of a round, a face is mirrored back only in the cameras whose arms and legs are doubted too, or, if none is
(a face mirrored alone), in the one whose face is doubted at least twice as clearly as any other's (the
camera truly mirrored sees the others' face; the other sees a blend); else in none.
"""

from __future__ import annotations

import logging

import numpy as np

from base.joints import mirror_name
from capture.cameras.group import CameraGroup
from triangulate.config import PLAIN_DLT

log = logging.getLogger(__name__)

SWAP_MARGIN = 0.5   # the mirrored labelling must be at least twice as close
CAP_MEDIANS = 4.0   # distances are capped at this many times the camera's median distance
MIN_CAP_PX = 20.0   # ... and at least at this many pixels
MIN_PAIRS = 2       # left/right pairs that must be seen in the frame (both labellings) to decide
ROUNDS = 2
FACE = ("eye", "ear", "mouth", "nose", "cheek")


def swap_groups(joint_names) -> list[tuple[np.ndarray, np.ndarray, bool]]:
    """Per group, the body first (a face decision may need it), then the face: the joint indices ``idx``, their
    mirrored partners ``mirror`` (both ``(k,)``) and whether it is the face."""
    names = list(joint_names)
    groups = []
    for is_face in (False, True):
        idx = [j for j, n in enumerate(names) if mirror_name(n) != n and mirror_name(n) in names
               and any(f in n for f in FACE) == is_face]
        if idx:
            groups.append((np.array(idx), np.array([names.index(mirror_name(names[j])) for j in idx]), is_face))
    return groups


def _ratio(pred: np.ndarray, xy: np.ndarray, ok: np.ndarray, idx: np.ndarray, mirror: np.ndarray) -> np.ndarray:
    """``(F,)`` the mirrored labels' capped distance to the projections ``pred (F, J, 2)`` over the detected
    labels' (a group's joints); inf where fewer than ``MIN_PAIRS`` pairs are seen in both labellings."""
    keep = np.linalg.norm(pred[:, idx] - xy[:, idx], axis=-1)           # (F, k)
    swap = np.linalg.norm(pred[:, idx] - xy[:, mirror], axis=-1)
    both = ok[:, idx] & ok[:, mirror] & np.isfinite(keep) & np.isfinite(swap)
    if not both.any():
        return np.full(len(pred), np.inf)
    cap = max(CAP_MEDIANS * float(np.median(keep[both])), MIN_CAP_PX)
    cost_keep = np.where(both, np.minimum(keep, cap), 0.0).sum(1)
    cost_swap = np.where(both, np.minimum(swap, cap), 0.0).sum(1)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(cost_keep > 0, cost_swap / cost_keep, np.inf)
    return np.where(both.sum(1) >= 2 * MIN_PAIRS, ratio, np.inf)


def _decide(pred: np.ndarray, xy: np.ndarray, ok: np.ndarray, idx: np.ndarray, mirror: np.ndarray) -> np.ndarray:
    """``(F,)`` True where the mirrored labels of one group fit the projections ``pred (F, J, 2)`` clearly better."""
    return _ratio(pred, xy, ok, idx, mirror) < SWAP_MARGIN


def fix_swaps(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray, joint_names
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Find and undo left/right swaps per camera and frame (module docstring).

    Args:
        cameras: the C cameras of ``xy``, in its order.
        xy: ``(C, F, J, 2)`` pixels, NaN where missing; score: ``(C, F, J)`` (0: unused).
        joint_names: ``(J,)`` names; ``left_x`` / ``right_x`` pairs are the ones that can swap.

    Returns:
        ``xy`` and ``score`` with the swapped frames' labels mirrored back (new arrays; the inputs are not
        changed), and ``swapped (C, F)``: True where a camera's frame was swapped back (in any group).
    """
    from triangulate.points import triangulate

    xy, score = np.array(xy, dtype=float), np.array(score, dtype=float)
    c, f = xy.shape[:2]
    swapped = np.zeros((c, f), dtype=bool)
    groups = swap_groups(joint_names)
    if c < 3 or not groups:
        return xy, score, swapped
    pred = np.empty(xy.shape)                 # each camera's joints as the other cameras see them
    stale = np.ones((c, f), dtype=bool)       # frames whose other cameras changed since pred was computed

    def refresh(k: int) -> None:
        if stale[k].any():
            others = [i for i in range(c) if i != k]
            frames = slice(None) if stale[k].all() else np.flatnonzero(stale[k])
            X = triangulate(cameras.subset(others), xy[others][:, frames], score[others][:, frames], PLAIN_DLT)
            pred[k][frames] = cameras.subset([k]).project(X)[0]
            stale[k] = False

    def usable(k: int) -> np.ndarray:
        return (score[k] > 0) & np.isfinite(xy[k]).all(-1)

    for _ in range(ROUNDS):
        changed = False
        allowed = _face_allowed(groups, pred, xy, usable, refresh) if groups[-1][2] else None   # a face group
        for k in range(c):
            refresh(k)
            ok = usable(k)
            for idx, mirror, face in groups:
                decided = _decide(pred[k], xy[k], ok, idx, mirror)
                if face:
                    decided &= allowed[k]
                flip = np.flatnonzero(decided)
                if flip.size:
                    rows = np.ix_(flip, idx)
                    xy[k][rows], score[k][rows] = xy[k][np.ix_(flip, mirror)], score[k][np.ix_(flip, mirror)]
                    swapped[k, flip] = True
                    stale[np.arange(c) != k, flip[:, None]] = True
                    changed = True
        if not changed:
            break
    return xy, score, swapped


def _face_allowed(groups, pred, xy, usable, refresh) -> np.ndarray:
    """``(C, F)`` where a camera's face may be mirrored back this round (module docstring): everywhere but in
    frames where two cameras' faces are doubted at the round's start; there, only in the cameras whose arms and
    legs are doubted too, or if none is, in the one whose face is doubted at least twice as clearly as any
    other's."""
    c, f = xy.shape[:2]
    ratio = np.full((2, c, f), np.inf)                  # face, body
    for k in range(c):
        refresh(k)
        for idx, mirror, face in groups:
            ratio[0 if face else 1, k] = _ratio(pred[k], xy[k], usable(k), idx, mirror)
    doubted, body = ratio < SWAP_MARGIN
    allowed = np.ones((c, f), dtype=bool)
    contested = doubted.sum(0) >= 2
    if contested.any():
        supported = doubted & body
        first, second = np.sort(ratio[0], axis=0)[:2]
        clearest = (ratio[0] == first) & (first < SWAP_MARGIN * second)   # at least twice as clear
        pick = np.where(supported.any(0), supported, clearest & doubted)
        allowed[:, contested] = pick[:, contested]
    return allowed


def describe(swapped: np.ndarray, camera_names) -> list[str]:
    """One line per camera with swapped frames: how many, and the stretches (first-last frame)."""
    lines = []
    for k, name in enumerate(camera_names):
        frames = np.flatnonzero(swapped[k])
        if frames.size:
            breaks = np.flatnonzero(np.diff(frames) > 1)
            starts, stops = frames[np.r_[0, breaks + 1]], frames[np.r_[breaks, frames.size - 1]]
            spans = ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in zip(starts, stops))
            lines.append(f"camera {name}: left and right swapped in {frames.size} of {swapped.shape[1]} frames "
                         f"({spans}); swapped back")
    return lines

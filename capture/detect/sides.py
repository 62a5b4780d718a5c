"""Left and right kept consistent over time: find the frames where a detector swapped them, and swap them back.

Detectors confuse a person's left and right for stretches of frames (BlazePose on the demo's cam02 swaps arms and
legs, not the face, in a third of the frames). A swap shows as a jump: the joints labelled left land where the right
ones were a frame before. Per group of left/right pairs (the face; the body's limbs: they swap independently), a
two-state Viterbi over the frames chooses for every frame "as detected" or "swapped", minimising

    sum over frames of  SWAP_COST x swapped  +  sum over consecutive frames of  motion cost,

where the motion cost of each joint is ``0.5 min(d^2, CAP^2)`` of its displacement ``d`` in units of ``MOTION``
x the person's size (x sqrt(frames apart)). A swap of one frame thus costs ~2x an arm's worth of jumps, far
more than ``SWAP_COST``; where left and right nearly coincide (a side view) the motion costs tie and the
detector's labels stand. A gap of more than ``MAX_GAP`` frames starts a new chain, decided on its own.
"""

from __future__ import annotations

import numpy as np

from base.joints import mirror_name

MOTION = 0.05      # typical frame-to-frame displacement of a joint, as a share of the person's size
CAP = 4.0          # displacements beyond CAP x MOTION cost the same: one wild joint cannot decide
SWAP_COST = 2.0    # cost of declaring one frame swapped: log-odds of a 1-in-8 prior that the detector swapped it
MAX_GAP = 15       # frames without the group after which continuity no longer says anything

# Arms and legs form one group: BlazePose mirrors the whole body at once, and where it briefly puts both legs
# on one leg (cam02, frames 42-45) the arms still carry the labelling across; the face swaps on its own.
GROUPS = {
    "face": ("eye", "ear", "mouth"),
    "body": ("shoulder", "elbow", "wrist", "knuckle", "hand", "pinky", "thumb", "index", "hip", "knee", "ankle",
             "heel", "toe", "foot"),
}


def side_groups(joint_names) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``{group: (left indices, right indices)}`` of the left/right pairs among ``joint_names``; pairs that fit
    no group in :data:`GROUPS` form the group ``"other"``."""
    names = list(joint_names)
    out: dict[str, tuple[list[int], list[int]]] = {}
    for i, name in enumerate(names):
        if not name.startswith("left_") or mirror_name(name) not in names:
            continue
        group = next((g for g, words in GROUPS.items() if any(w in name for w in words)), "other")
        left, right = out.setdefault(group, ([], []))
        left.append(i)
        right.append(names.index(mirror_name(name)))
    return {g: (np.array(left), np.array(right)) for g, (left, right) in out.items()}


def _motion_costs(pts: np.ndarray, frames_apart: np.ndarray, scale: float) -> np.ndarray:
    """``(N-1, 2, 2)`` cost of going from state a at one observed frame to state b at the next.

    ``pts (N, 2, K, 2)``: the group's left (0) and right (1) joints per observed frame, pixels.
    """
    a, b = pts[:-1], pts[1:]
    cost = np.zeros((len(b), 2, 2))
    unit = scale * MOTION * np.sqrt(frames_apart)[:, None]
    for sa in (0, 1):
        for sb in (0, 1):
            pa = a[:, ::-1] if sa else a
            pb = b[:, ::-1] if sb else b
            d = np.linalg.norm(pa - pb, axis=-1).reshape(len(b), -1) / unit
            both = np.isfinite(d)
            cost[:, sa, sb] = 0.5 * np.where(both, np.minimum(np.where(both, d, 0.0) ** 2, CAP ** 2), 0.0).sum(1)
    return cost


def _viterbi(pair_cost: np.ndarray, n: int) -> np.ndarray:
    """``(n,)`` 0/1 states minimising SWAP_COST x swaps + the ``(n-1, 2, 2)`` transition costs."""
    total = np.array([0.0, SWAP_COST])
    back = np.zeros((n, 2), dtype=int)
    for t in range(1, n):
        step = total[:, None] + pair_cost[t - 1]              # (from, to)
        back[t] = np.argmin(step, axis=0)                     # ties keep the earlier state 0 (as detected)
        total = step[back[t], [0, 1]] + np.array([0.0, SWAP_COST])
    states = np.zeros(n, dtype=int)
    states[-1] = int(np.argmin(total))
    for t in range(n - 1, 0, -1):
        states[t - 1] = back[t, states[t]]
    return states


def find_swaps(xy: np.ndarray, joint_names) -> dict[str, np.ndarray]:
    """The frames where each left/right group of one person's track is swapped.

    Args:
        xy: ``(F, J, 2)`` one person's joints over time, pixels; NaN where missing.
        joint_names: ``(J,)`` canonical names.

    Returns:
        ``{group: (F,) bool}``, True where that group's left and right should be exchanged.
    """
    f = xy.shape[0]
    seen_joints = np.isfinite(xy).all(-1)
    extent = [np.ptp(xy[t, seen_joints[t]], axis=0) for t in range(f) if seen_joints[t].sum() >= 2]
    scale = float(np.median(np.linalg.norm(extent, axis=-1))) if extent else 0.0
    out = {}
    for group, (left, right) in side_groups(joint_names).items():
        swapped = np.zeros(f, dtype=bool)
        observed = np.flatnonzero(seen_joints[:, left].any(1) & seen_joints[:, right].any(1))
        if scale > 0 and observed.size > 1:
            for chain in np.split(observed, np.flatnonzero(np.diff(observed) > MAX_GAP) + 1):
                if chain.size > 1:
                    pts = np.stack([xy[chain][:, left], xy[chain][:, right]], axis=1)      # (N, 2, K, 2)
                    cost = _motion_costs(pts, np.diff(chain).astype(float), scale)
                    swapped[chain] = _viterbi(cost, chain.size).astype(bool)
        out[group] = swapped
    return out


def fix_sides(xy: np.ndarray, score: np.ndarray, joint_names) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Undo a detector's left/right swaps in one person's track (see :func:`find_swaps`).

    Args:
        xy: ``(F, J, 2)`` pixels, NaN where missing.
        score: ``(F, J)`` confidences.
        joint_names: ``(J,)`` canonical names.

    Returns:
        ``(xy, score, swapped)``: corrected copies and ``(F,)`` bool, True where any group was exchanged.
    """
    xy, score = xy.copy(), score.copy()
    swapped_any = np.zeros(xy.shape[0], dtype=bool)
    groups = side_groups(joint_names)
    for group, swapped in find_swaps(xy, joint_names).items():
        left, right = groups[group]
        rows = np.flatnonzero(swapped)[:, None]
        xy[rows, np.concatenate([left, right])] = xy[rows, np.concatenate([right, left])]
        score[rows, np.concatenate([left, right])] = score[rows, np.concatenate([right, left])]
        swapped_any |= swapped
    return xy, score, swapped_any

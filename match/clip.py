"""Matching a clip's annotated frames jointly: the best path through the teaching frames (Viterbi).

For annotated frames ``q_1 < q_2 < ...`` of one clip (frame numbers at ``clip_fps``), the path picks one library
row per frame minimising ``sum_t e_t(n_t) + sum_t c(n_{t-1}, n_t)``. A step between rows of one motion expects
the teaching frame to advance by ``delta = (q_t - q_{t-1}) * fps_motion / clip_fps`` (original frame numbers;
``clip_fps`` None, an annotation file without ``fps``: ``delta = q_t - q_{t-1}``, the teaching rate assumed);
``c = jump_px * max(0, |advance - delta| - slack)`` with ``slack = slack_frames + speed_tolerance * delta``.
Going backwards in time and changing motion are not allowed, so a path stays within one motion. Only rows with
a finite score take part (a shortlist's proposals, shared by the clip's frames: :func:`clip_candidates`).
"""

from __future__ import annotations

import logging

import numpy as np

from base.errors import InputError
from match.config import DEFAULT, MatchConfig, ViterbiConfig, applied_smoothing
from match.matcher import AMBIGUITY_WINDOW, choose, proposals, rerank, score_frames
from match.result import Clicks, MatchResult
from teaching.library import Library

log = logging.getLogger(__name__)

#: At most this many rows per frame enter the path search (the lowest scores); bounds the (K, K) step matrices.
MAX_STATES = 2000


def _states(e: np.ndarray) -> np.ndarray:
    """Rows with a finite score, at most :data:`MAX_STATES` of the lowest, in row order."""
    rows = np.flatnonzero(np.isfinite(e))
    if len(rows) > MAX_STATES:
        rows = np.sort(rows[np.argsort(e[rows], kind="stable")[:MAX_STATES]])
    return rows


def transition_cost(library: Library, prev: np.ndarray, rows: np.ndarray, dq: float, clip_fps: float | None,
                    options: ViterbiConfig) -> np.ndarray:
    """``(len(prev), len(rows))`` cost of stepping from library rows ``prev`` to ``rows`` over ``dq`` clip frames, px.

    inf across motions and for steps back in time.
    """
    m_prev, m_next = library.motion_index[prev], library.motion_index[rows]
    delta = dq * library.fps[m_next][None, :] / clip_fps if clip_fps else np.full((1, len(rows)), float(dq))
    advance = (library.frame_index[rows][None, :] - library.frame_index[prev][:, None]).astype(float)
    slack = options.slack_frames + options.speed_tolerance * delta
    cost = options.jump_px * np.maximum(0.0, np.abs(advance - delta) - slack)
    return np.where((m_prev[:, None] == m_next[None, :]) & (advance >= 0), cost, np.inf)


def path_costs(library: Library, e: np.ndarray, query_frames, clip_fps: float | None,
               options: ViterbiConfig | None = None) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Each state's cost of the best path through it, by a forward and a backward pass.

    Args: as for :func:`best_path`.

    Returns:
        ``(states, through)``: per annotated frame t, the library rows taking part ``(K_t,)`` and ``(K_t,)`` the
        cost of the best whole path that passes row ``states[t][k]`` at frame t, px (inf: no finite path). The
        best path's cost is ``through[t].min()`` at every t.
    """
    options = DEFAULT.viterbi if options is None else options
    e, q = np.asarray(e, float), np.asarray(query_frames, float)
    states = [_states(row) for row in e]
    if any(len(s) == 0 for s in states):
        return states, [np.full(len(s), np.inf) for s in states]
    step = lambda t: transition_cost(library, states[t - 1], states[t], q[t] - q[t - 1], clip_fps,  # noqa: E731
                                     options)
    forward = [e[0, states[0]]]
    for t in range(1, len(q)):
        forward.append((forward[-1][:, None] + step(t)).min(axis=0) + e[t, states[t]])
    backward = [np.zeros(len(states[-1]))]
    for t in range(len(q) - 1, 0, -1):
        backward.insert(0, (step(t) + (backward[0] + e[t, states[t]])[None, :]).min(axis=1))
    return states, [f + b for f, b in zip(forward, backward)]


def best_path(library: Library, e: np.ndarray, query_frames, clip_fps: float | None,
              options: ViterbiConfig | None = None) -> np.ndarray:
    """The library row of each annotated frame on the lowest-cost path.

    Args:
        library: N teaching frames.
        e: ``(T, N)`` per-frame scores, pixels (inf: failed or not fitted).
        query_frames: ``(T,)`` strictly increasing annotated frame numbers of one clip.
        clip_fps: the clip's frame rate.
        options: the transition cost.

    Returns:
        ``(T,)`` library rows; -1 everywhere when no finite path exists (e.g. a frame with no finite score).
    """
    options = DEFAULT.viterbi if options is None else options
    e, q = np.asarray(e, float), np.asarray(query_frames, float)
    if len(q) == 0:
        return np.zeros(0, int)
    states = [_states(row) for row in e]
    if any(len(s) == 0 for s in states):
        return np.full(len(q), -1)
    cost, back = e[0, states[0]], []
    for t in range(1, len(q)):
        total = cost[:, None] + transition_cost(library, states[t - 1], states[t], q[t] - q[t - 1], clip_fps, options)
        arg = np.argmin(total, axis=0)
        back.append(arg)
        cost = total[arg, np.arange(len(states[t]))] + e[t, states[t]]
    if not np.isfinite(cost).any():
        return np.full(len(q), -1)
    path = [int(np.argmin(cost))]
    for arg in reversed(back):
        path.append(int(arg[path[-1]]))
    path.reverse()
    return np.array([states[t][k] for t, k in enumerate(path)], dtype=int)


def path_rivals(library: Library, states, through, path: np.ndarray,
                window: int = AMBIGUITY_WINDOW) -> list[tuple[int, float, float]]:
    """Per annotated frame, ``(row, cost, best cost)``: the best path that avoids the chosen row (and the rows
    within ``window`` of it in its motion) at that frame, its cost, and the best path's cost (so their ratio, the
    frame's ``ambiguity``, is >= 1); row -1 and cost inf when no such path exists."""
    out = []
    for rows, cost, best in zip(states, through, path):
        near = (library.motion_index[rows] == library.motion_index[best]) & (np.abs(rows - best) <= window)
        other = np.where(near, np.inf, cost)
        k = int(np.argmin(other)) if len(other) else -1
        top = float(cost[rows == best][0]) if (rows == best).any() else float(np.min(cost))
        out.append((int(rows[k]), float(other[k]), top) if k >= 0 and np.isfinite(other[k]) else (-1, np.inf, top))
    return out


def shifted_rows(library: Library, rows: np.ndarray, advance: np.ndarray) -> np.ndarray:
    """For library ``rows (R,)``, the row of the same motion whose original frame is nearest to each row's frame
    plus ``advance (R,)`` teaching frames."""
    out = np.empty(len(rows), int)
    for m in np.unique(library.motion_index[rows]):
        inside = np.flatnonzero(library.motion_index == m)
        frames = library.frame_index[inside]
        pick = library.motion_index[rows] == m
        target = library.frame_index[rows[pick]] + advance[pick]
        k = np.clip(np.searchsorted(frames, target), 1, max(len(frames) - 1, 1))
        lower = np.clip(k - 1, 0, len(frames) - 1)
        k = np.clip(k, 0, len(frames) - 1)
        nearer = np.abs(frames[lower] - target) <= np.abs(frames[k] - target)
        out[pick] = inside[np.where(nearer, lower, k)]
    return out


def _of(clip: str) -> str:
    return f" of clip {clip!r}" if clip else ""


def clip_candidates(library: Library, frames: list[Clicks], clip_fps: float | None, conf: MatchConfig,
                    index, clip: str = "") -> list[np.ndarray]:
    """The rows the index proposes for each frame of a clip, shared: frame u gets its own candidates and every
    other frame t's moved by the expected advance ``(q_u - q_t) * fps_motion / clip_fps`` (and their neighbours),
    so that a path through any frame's candidates is scored at every frame.

    Raises:
        InputError: a frame with fewer than 3 usable parts.
    """
    own = []
    for c in frames:
        try:
            own.append(proposals(index, c, conf))
        except InputError as exc:
            raise InputError(f"frame {c.frame}{_of(clip)}: {exc.detail}") from None
    out = []
    for u, cu in enumerate(frames):
        rows = [own[u]]
        for t, ct in enumerate(frames):
            if t != u and len(own[t]):
                adv = (cu.frame - ct.frame) * (library.fps[library.motion_index[own[t]]] / clip_fps if clip_fps
                                               else np.ones(len(own[t])))
                moved = shifted_rows(library, own[t], adv)
                rows += [moved, _neighbour(library, moved, -1), _neighbour(library, moved, 1)]
        out.append(np.unique(np.concatenate(rows)))
    return out


def _neighbour(library: Library, rows: np.ndarray, step: int) -> np.ndarray:
    """``rows + step`` where that row is in the same motion, else ``rows``."""
    near = np.clip(rows + step, 0, len(library) - 1)
    return np.where(library.motion_index[near] == library.motion_index[rows], near, rows)


def match_clip(library: Library, frames: list[Clicks], clip_fps: float | None, conf: MatchConfig | None = None,
               index=None, clip: str = "") -> list[MatchResult]:
    """Match the annotated frames of one clip; with ``conf.smoothing == "viterbi"`` (or ``"auto"`` and a clip id
    ``clip``) jointly (best path).

    Args:
        library: N teaching frames.
        frames: the clip's clicked frames (distinct frame numbers, any order).
        clip_fps: the clip's frame rate (the annotation file's ``fps``); None: the teaching motions' own (the
            caller warns).
        conf: as for :func:`match.matcher.match_clicks`.
        index: a shortlist of ``library`` (:class:`match.shortlist.Shortlist` or
            :class:`match.index.CoarseIndex`), or None.
        clip: the clip id recorded in the results.

    Returns:
        One :class:`MatchResult` per frame, in the order given. Without a finite path (a frame nothing could be
        fitted to) each frame is chosen on its own.

    Raises:
        InputError: a frame with fewer than 3 usable parts.
    """
    conf = applied_smoothing(DEFAULT if conf is None else conf, clip, len(frames))
    jointly = conf.smoothing == "viterbi" and len(frames) >= 2
    shared = clip_candidates(library, frames, clip_fps, conf, index, clip) if jointly and index is not None else None
    scores = []
    for i, c in enumerate(frames):
        try:
            scores.append(score_frames(library, c, conf, index, None if shared is None else shared[i]))
        except InputError as exc:
            raise InputError(f"frame {c.frame}{_of(clip)}: {exc.detail}") from None
    if not jointly:
        return [choose(library, rerank(library, s, conf), conf, clip=clip) for s in scores]
    order = np.argsort([c.frame for c in frames], kind="stable")
    path = best_path(library, np.stack([scores[i].ranked for i in order]), [frames[i].frame for i in order],
                     clip_fps, conf.viterbi)
    if path[0] < 0:
        log.warning("clip %r: no finite path through the teaching frames; matching its frames one by one", clip)
        return [choose(library, s, conf, clip=clip) for s in scores]
    states, through = path_costs(library, np.stack([scores[i].ranked for i in order]),
                                 [frames[i].frame for i in order], clip_fps, conf.viterbi)
    rivals = path_rivals(library, states, through, path)
    best = dict(zip(order.tolist(), zip(path.tolist(), rivals)))
    return [choose(library, s, conf, best=best[i][0], clip=clip, rival=best[i][1]) for i, s in enumerate(scores)]

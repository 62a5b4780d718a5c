"""Matching a clip's annotated frames jointly: the best path through the teaching frames (Viterbi).

For annotated frames ``q_1 < q_2 < ...`` of one clip (frame numbers at ``clip_fps``), the path picks one library
row per frame minimising ``sum_t e_t(n_t) + sum_t c(n_{t-1}, n_t)``. A step between rows of one motion expects
the teaching frame to advance by ``delta = (q_t - q_{t-1}) * fps_motion / clip_fps`` (original frame numbers);
``c = jump_px * max(0, |advance - delta| - slack)`` with ``slack = slack_frames + speed_tolerance * delta``.
Going backwards in time and changing motion are not allowed, so a path stays within one motion. Only rows with
a finite score take part (the coarse index's candidates for large libraries).
"""

from __future__ import annotations

import logging

import numpy as np

from base.errors import InputError
from match.config import DEFAULT, MatchConfig, ViterbiConfig
from match.matcher import choose, score_frames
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


def transition_cost(library: Library, prev: np.ndarray, rows: np.ndarray, dq: float, clip_fps: float,
                    options: ViterbiConfig) -> np.ndarray:
    """``(len(prev), len(rows))`` cost of stepping from library rows ``prev`` to ``rows`` over ``dq`` clip frames, px.

    inf across motions and for steps back in time.
    """
    m_prev, m_next = library.motion_index[prev], library.motion_index[rows]
    delta = dq * library.fps[m_next][None, :] / clip_fps
    advance = (library.frame_index[rows][None, :] - library.frame_index[prev][:, None]).astype(float)
    slack = options.slack_frames + options.speed_tolerance * delta
    cost = options.jump_px * np.maximum(0.0, np.abs(advance - delta) - slack)
    return np.where((m_prev[:, None] == m_next[None, :]) & (advance >= 0), cost, np.inf)


def best_path(library: Library, e: np.ndarray, query_frames, clip_fps: float,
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


def match_clip(library: Library, frames: list[Clicks], clip_fps: float, conf: MatchConfig | None = None,
               index=None, clip: str = "") -> list[MatchResult]:
    """Match the annotated frames of one clip; with ``conf.smoothing == "viterbi"`` jointly (best path).

    Args:
        library: N teaching frames.
        frames: the clip's clicked frames (distinct frame numbers, any order).
        clip_fps: the clip's frame rate (the annotation file's ``fps``).
        conf: as for :func:`match.matcher.match_clicks`.
        index: a :class:`match.index.CoarseIndex` of ``library``, or None.
        clip: the clip id recorded in the results.

    Returns:
        One :class:`MatchResult` per frame, in the order given. Without a finite path (a frame nothing could be
        fitted to) each frame is chosen on its own.

    Raises:
        InputError: a frame with fewer than 3 usable parts.
    """
    conf = DEFAULT if conf is None else conf
    scores = []
    for c in frames:
        try:
            scores.append(score_frames(library, c, conf, index))
        except InputError as exc:
            raise InputError(f"frame {c.frame}{f' of clip {clip!r}' if clip else ''}: {exc.detail}") from None
    if conf.smoothing != "viterbi" or len(frames) < 2:
        return [choose(library, s, conf, clip=clip) for s in scores]
    order = np.argsort([c.frame for c in frames], kind="stable")
    path = best_path(library, np.stack([scores[i].ranked for i in order]), [frames[i].frame for i in order],
                     clip_fps, conf.viterbi)
    if path[0] < 0:
        log.warning("clip %r: no finite path through the teaching frames; matching its frames one by one", clip)
        return [choose(library, s, conf, clip=clip) for s in scores]
    best = dict(zip(order.tolist(), path.tolist()))
    return [choose(library, s, conf, best=best[i], clip=clip) for i, s in enumerate(scores)]

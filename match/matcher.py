"""Scoring every teaching frame against one broadcast frame's clicks, smoothing, and choosing the best.

A score per teaching frame from :func:`match.viewpoint.fit_viewpoint`: the paper's ``e_n = sum_k e'_k`` or ours,
``rss = sqrt(cost)``, the root of the fit's own objective (with ``swap``: the lower of the clicks as labelled and
left/right-swapped, the latter plus ``swap_penalty_px``), then (paper) the 3-tap mean
``e_w(n) = (e(n-1) + e(n) + e(n+1)) / 3`` within each motion, and ``n* = argmin e_w``. Failed fits score +inf and
never win. With a shortlist (the cascade of :mod:`match.shortlist`, or the similarity index of :mod:`match.index`)
only its proposals and their neighbours are fitted, and only proposals may win.
"""

from __future__ import annotations

import collections
import dataclasses
import logging
from dataclasses import dataclass

import numpy as np

from base.errors import InputError
from base.joints import LIMB_JOINTS, mirror_name, parts_for
from match.config import DEFAULT, SMOOTHING, MatchConfig, applied_smoothing
from match.rerank import SEGMENTS
from match.residuals import Targets, build_targets
from match.result import Clicks, MatchResult, RunnerUp
from match.viewpoint import ViewpointFit, fit_viewpoint, resolve_camera
from teaching.library import Library

log = logging.getLogger(__name__)

#: Frames within this many library rows of the choice (same motion) do not count as rivals for ``ambiguity``.
AMBIGUITY_WINDOW = 3
NOT_PROPOSED = "not proposed by the shortlist"      # the cascade's and the similarity index's


def smooth_scores(e: np.ndarray, motion_index: np.ndarray, smoothing: str | None = None) -> np.ndarray:
    """Smooth per-frame scores over neighbouring teaching frames, never across a motion boundary.

    Args:
        e: ``(N,)`` scores, pixels; +inf (or NaN) marks a failed frame.
        motion_index: ``(N,)`` motion of each frame, frames grouped motion after motion.
        smoothing: ``"3tap"`` (mean of the finite taps among n-1, n, n+1 of the same motion; ``"auto"`` too,
            which is 3-tap for a frame matched on its own); ``"none"`` and ``"viterbi"`` (which smooths over the
            clip instead) return ``e``. None: the ``[match]`` default.

    Returns:
        ``(N,)`` smoothed scores; a failed centre stays +inf.
    """
    smoothing = DEFAULT.smoothing if smoothing is None else smoothing
    if smoothing not in SMOOTHING:
        raise ValueError(f"smoothing must be one of {SMOOTHING}, got {smoothing!r}")
    e = np.where(np.isfinite(e), e, np.inf)
    if smoothing not in ("3tap", "auto") or len(e) == 0:
        return e.copy()
    motion = np.asarray(motion_index)
    pad_e = np.concatenate([[np.inf], e, [np.inf]])
    pad_m = np.concatenate([[-1], motion, [-1]])
    taps = np.stack([pad_e[:-2], e, pad_e[2:]])                       # (3, N)
    same = np.stack([pad_m[:-2] == motion, np.ones(len(e), bool), pad_m[2:] == motion])
    use = same & np.isfinite(taps)
    mean = np.where(use, taps, 0.0).sum(0) / np.maximum(use.sum(0), 1)
    return np.where(np.isfinite(e), mean, np.inf)


def runner_up(e_w: np.ndarray, motion_index: np.ndarray, best: int, window: int = AMBIGUITY_WINDOW) -> int:
    """Row of the lowest finite ``e_w`` outside ``best +- window`` frames of the same motion; -1 if none."""
    rows = np.arange(len(e_w))
    near = (motion_index == motion_index[best]) & (np.abs(rows - best) <= window)
    rivals = np.where(~near & np.isfinite(e_w), e_w, np.inf)
    return int(np.argmin(rivals)) if len(rivals) and np.isfinite(rivals.min()) else -1


def ambiguity(e_w: np.ndarray, motion_index: np.ndarray, best: int, window: int = AMBIGUITY_WINDOW) -> float:
    """Runner-up ``e_w`` (see :func:`runner_up`) divided by ``e_w[best]``; >= 1.

    inf when there is no finite runner-up (or the best is exactly 0 and the runner-up is not).
    """
    rival = runner_up(e_w, motion_index, best, window)
    if rival < 0:
        return np.inf
    runner, top = e_w[rival], e_w[best]
    if top == 0:
        return 1.0 if runner == 0 else np.inf
    return float(runner / top)


@dataclass(frozen=True, eq=False)
class FrameScores:
    """Every teaching frame's score for one clicked frame, before a choice is made.

    Attributes:
        clicks: the clicked frame.
        targets: ``(plain,)`` or ``(plain, swapped)`` readings of the clicks.
        fits: one :class:`ViewpointFit` per reading (one and the same: the readings are fitted as one batch, the
            swapped one as the plain clicks against the model with left and right relabelled).
        pos: ``(N,)`` each row's position in its reading's fit, or -1 when not fitted.
        reading: ``(N,)`` which reading gave each row's score (0 plain, 1 swapped).
        scores: ``(N,)`` each row's score (``conf.score``: ``e_n`` or ``rss``), pixels (inf: failed or not
            fitted); smoothed: ``(N,)`` after ``conf.smoothing`` (the paper's 3-tap ``e_w``).
        eligible: ``(N,)`` rows allowed to win (all fitted rows, or the shortlist's proposals).
        reasons: ``(N,)`` why a row has no score.
        index_used: a shortlist chose the fitted rows; rows_scored: how many rows were fitted (any reading).
        reranked: :class:`match.rerank.Reranked` per reading when the best rows were re-ranked (:func:`rerank`);
            reranked_scores: ``(N,)`` their scores, px (inf elsewhere), or None.
    """

    clicks: Clicks
    targets: tuple[Targets, ...]
    fits: tuple[ViewpointFit, ...]
    pos: np.ndarray
    reading: np.ndarray
    scores: np.ndarray
    smoothed: np.ndarray
    eligible: np.ndarray
    reasons: tuple[str, ...]
    index_used: bool = False
    rows_scored: int = 0
    reranked: tuple = ()
    reranked_scores: np.ndarray | None = None

    @property
    def ranked(self) -> np.ndarray:
        """``(N,)`` ``smoothed`` (the re-ranked scores after :func:`rerank`) where eligible, else inf: what the
        argmin runs over."""
        return np.where(self.eligible, self.smoothed if self.reranked_scores is None else self.reranked_scores,
                        np.inf)


def frame_score(fit: ViewpointFit, score: str) -> np.ndarray:
    """``(N,)`` each fitted frame's score, px: ``e_n`` (paper) or ``rss = sqrt(cost)``; +inf where the fit failed."""
    if score == "e_n":
        return fit.error_px
    return np.where(np.isfinite(fit.error_px), np.sqrt(np.maximum(fit.cost, 0.0)), np.inf)


def readings(clicks: Clicks, conf: MatchConfig) -> tuple[Targets, ...]:
    """The clicks as labelled and (``conf.swap``) left/right-swapped, as fit targets.

    Raises:
        InputError: fewer than 3 usable parts.
    """
    parts = parts_for(conf.parts)
    plain = build_targets(clicks, parts, conf.residual, tangential_weight=conf.tangential_weight)
    if not conf.swap:
        return (plain,)
    return plain, build_targets(clicks.swapped(), parts, conf.residual,
                                tangential_weight=conf.tangential_weight)


def score_frames(library: Library, clicks: Clicks, conf: MatchConfig | None = None, index=None,
                 proposed_rows: np.ndarray | None = None) -> FrameScores:
    """Fit the teaching frames (all, or a shortlist's proposals and their neighbours) to ``clicks``.

    Args:
        library: N teaching frames ``(N, J, 3)`` metres, concatenated over motions.
        clicks: one broadcast frame's clicked joints, pixels.
        conf: parts, residual, swap, fit and smoothing.
        index: a shortlist of ``library`` (:class:`match.shortlist.Shortlist`, the cascade, or
            :class:`match.index.CoarseIndex`) whose proposals (and their neighbours) are the only rows fitted, or None
            to fit every frame.
        proposed_rows: with an index, the rows to fit and let win instead of its own proposals (a clip's
            frames share their candidates, :func:`match.clip.match_clip`).

    Raises:
        InputError: fewer than 3 usable parts, or clicked joints the teaching set does not have.
    """
    conf = applied_smoothing(DEFAULT if conf is None else conf)
    targets = readings(clicks, conf)
    fit_conf = resolve_camera(conf.fit, clicks.xy, clicks.image_wh, clicks.focal_px)
    # reading r fits the plain clicks with the model's left and right relabelled (r = 1): the same pairs of model
    # joint and click as fitting the swapped clicks, so both readings are one batch (agrees to 1e-10 px^2)
    names = [[mirror_name(j) if r == 1 else j for j in targets[0].joint_names] for r in range(len(targets))]
    absent = sorted({j for js in names for j in js if j not in library.joint_names})
    if absent:
        raise InputError(f"teaching set has no joints {absent}; it has {list(library.joint_names)}")
    n = len(library)
    eligible = np.zeros(n, bool) if index is not None else np.ones(n, bool)
    e_r, pos_r = np.full((len(targets), n), np.inf), np.full((len(targets), n), -1)
    rows = np.arange(n)
    if index is not None:
        proposed = (index.propose(targets, conf, fit_conf) if proposed_rows is None
                    else [np.asarray(proposed_rows, int)])
        proposed = np.unique(np.concatenate(proposed))
        eligible[proposed] = True               # a neighbour's 3-tap mean lacks its own unfitted neighbour
        # every reading fits every proposed row and its neighbours: their scores (the lower reading's) and 3-tap
        # means are then the exact search's
        rows = _with_neighbours(library, proposed, conf.smoothing in ("3tap", "auto"))
    xyz, m = library.xyz[rows], len(rows)
    fit = fit_viewpoint(np.concatenate([xyz[:, [library.joint_names.index(j) for j in js]] for js in names]),
                        targets[0], fit_conf)
    score = frame_score(fit, conf.score).reshape(len(targets), m)
    for r in range(len(targets)):
        e_r[r, rows] = score[r] + (conf.swap_penalty_px if r == 1 else 0.0)
        pos_r[r, rows] = r * m + np.arange(m)
    fits = [fit] * len(targets)
    reading = np.argmin(e_r, axis=0)
    cols = np.arange(n)
    e, pos = e_r[reading, cols], pos_r[reading, cols]
    reading = np.where(pos >= 0, reading, 0)
    pos = pos_r[reading, cols]
    reasons = [NOT_PROPOSED if index is not None else ""] * n           # a list: object arrays of N are slow
    for row, p in zip(rows.tolist(), pos[rows].tolist()):
        reasons[row] = fit.reasons[p]
    e_w = smooth_scores(e, library.motion_index, conf.smoothing)
    return FrameScores(clicks, targets, tuple(fits), pos, reading, e, e_w, eligible & np.isfinite(e_w),
                       tuple(reasons), index is not None, int((pos_r >= 0).any(0).sum()))


def proposals(index, clicks: Clicks, conf: MatchConfig) -> np.ndarray:
    """The rows ``index`` proposes for ``clicks`` over every label reading, sorted, unique.

    Raises:
        InputError: fewer than 3 usable parts.
    """
    fit_conf = resolve_camera(conf.fit, clicks.xy, clicks.image_wh, clicks.focal_px)
    rows = index.propose(readings(clicks, conf), conf, fit_conf)
    return np.unique(np.concatenate(rows)) if rows else np.zeros(0, int)


def rerank(library: Library, scores: FrameScores, conf: MatchConfig) -> FrameScores:
    """``scores`` with the ``conf.rerank`` best rows and their neighbours rescored by :mod:`match.rerank` (segment
    length scales), and only those eligible; unchanged when off, or when the set lacks a limb joint."""
    from match.rerank import rerank_rows

    if conf.rerank == 0:
        return scores
    ranked = scores.ranked
    best = np.argsort(ranked, kind="stable")[:conf.rerank]
    best = best[np.isfinite(ranked[best])]
    if len(best) == 0 or not set(LIMB_JOINTS) <= set(library.joint_names):
        return scores
    rows = _with_neighbours(library, best, True)
    rows = rows[np.isfinite(scores.scores[rows])]
    cols = [library.joint_names.index(j) for j in LIMB_JOINTS]
    again, out = np.full(len(ranked), np.inf), []
    for r, t in enumerate(scores.targets):
        mine = rows[scores.reading[rows] == r]
        if len(mine):
            done = rerank_rows(library.xyz[mine][:, cols], mine, t, conf, scores.clicks.focal_px)
            again[mine] = done.scores + (conf.swap_penalty_px if r == 1 else 0.0)
            out.append(done)
    return dataclasses.replace(scores, eligible=np.isfinite(again), reranked=tuple(out), reranked_scores=again)


def _with_neighbours(library: Library, rows: np.ndarray, neighbours: bool) -> np.ndarray:
    """``rows`` and (``neighbours``) the rows right before and after each within its motion, sorted, unique."""
    if not neighbours:
        return np.unique(rows)
    home, near = np.tile(rows, 3), np.concatenate([rows - 1, rows, rows + 1])
    inside = (near >= 0) & (near < len(library))
    near, home = near[inside], home[inside]
    return np.unique(near[library.motion_index[near] == library.motion_index[home]])


def choose(library: Library, scores: FrameScores, conf: MatchConfig, best: int | None = None,
           clip: str = "", rival: tuple[int, float, float] | None = None) -> MatchResult:
    """The :class:`MatchResult` for library row ``best`` (default: the argmin of the eligible smoothed scores).

    ``rival``: ``(row, its cost, the choice's cost)`` when the choice was made on other costs than ``scores``
    (a clip's best path: :func:`match.clip.match_clip`); the runner-up and ``ambiguity`` then compare those.
    """
    conf = applied_smoothing(conf)
    ranked = scores.ranked
    if best is None:
        if len(ranked) == 0 or not np.isfinite(ranked).any():
            return _failed(library, scores, conf, _failure_summary(scores.reasons), clip)
        best = int(np.argmin(ranked))
    fit, i, scales = scores.fits[scores.reading[best]], scores.pos[best], None
    for done in scores.reranked:
        if best in done.rows:
            k = int(np.flatnonzero(done.rows == best)[0])
            fit, i, scales = done.fit, k, dict(zip(SEGMENTS, done.scales[k].tolist()))
    camera = fit.camera(i)
    xyz = library.xyz[best]
    if rival is None:
        row = runner_up(ranked, library.motion_index, best)
        rival = (row, ranked[row] if row >= 0 else np.inf, ranked[best])
    log.debug("clicks frame %d: library row %d, score %.3g px", scores.clicks.frame, best, ranked[best])
    return MatchResult(
        ok=True, reason="", motion=library.motion_names[library.motion_index[best]],
        teaching_frame=int(library.frame_index[best]), library_index=best, score=float(ranked[best]),
        scores=scores.scores, smoothed_scores=scores.smoothed, frame_reasons=scores.reasons,
        part_names=scores.targets[0].part_names,
        part_residuals_px=fit.part_rms_px[i], camera=camera, mirrored=bool(fit.mirrored[i]),
        swapped=bool(scores.reading[best] == 1), joint_names=library.joint_names, joints3d=xyz,
        joints2d=camera.project(xyz), joints_cam=camera.to_camera(xyz),
        ambiguity=_ratio(rival[1], rival[2]), mirror_ambiguity=fit.mirror_ambiguity(i),
        runner_up=_runner(library, *rival), residual=conf.residual, smoothing=conf.smoothing,
        query_frame=scores.clicks.frame, clip=clip, index_used=scores.index_used, rows_scored=scores.rows_scored,
        segment_scales=scales)


def _ratio(rival: float, top: float) -> float:
    """``rival / top`` (>= 1 when ``top`` is the minimum); inf without a finite rival, 1 when both are 0."""
    if not np.isfinite(rival):
        return np.inf
    if top == 0:
        return 1.0 if rival == 0 else np.inf
    return float(rival / top)


def _runner(library: Library, row: int, cost: float, top: float) -> RunnerUp | None:
    if row < 0 or not np.isfinite(cost):
        return None
    return RunnerUp(library.motion_names[library.motion_index[row]], int(library.frame_index[row]), row,
                    float(cost), _ratio(cost, top))


def match_clicks(library: Library, clicks: Clicks, conf: MatchConfig | None = None, index=None,
                 clip: str = "") -> MatchResult:
    """Fit the teaching frames to one frame's clicks and return the best one (paper §3, vectorised over frames).

    Args:
        library: N teaching frames ``(N, J, 3)`` metres, concatenated over motions.
        clicks: one broadcast frame's clicked joints, pixels.
        conf: the ``[match]`` table, :data:`match.config.DEFAULT` (ours, when None) or :data:`match.config.PAPER`
            or any other :class:`~match.config.MatchConfig`; ``"viterbi"`` smoothing acts as ``"none"`` on a single
            frame, ``"auto"`` as ``"3tap"``.
        index: a shortlist of ``library`` (:class:`match.shortlist.Shortlist` or :class:`match.index.CoarseIndex`),
            or None to fit every frame.
        clip: the clip id to record in the result.

    Returns:
        A :class:`MatchResult`; ``ok=False`` with a reason when no teaching frame could be fitted.

    Raises:
        InputError: fewer than 3 usable parts, or clicked joints the teaching set does not have.
    """
    conf = applied_smoothing(DEFAULT if conf is None else conf)        # once, not in each step
    return choose(library, rerank(library, score_frames(library, clicks, conf, index), conf), conf, clip=clip)


def _failed(library: Library, scores: FrameScores, conf: MatchConfig, reason: str, clip: str) -> MatchResult:
    """Falsy MatchResult when no teaching frame could be fitted."""
    j, p = len(library.joint_names), len(scores.targets[0].part_names)
    return MatchResult(
        ok=False, reason=reason, motion="", teaching_frame=-1, library_index=-1, score=np.inf, scores=scores.scores,
        smoothed_scores=scores.smoothed,
        frame_reasons=scores.reasons, part_names=scores.targets[0].part_names, part_residuals_px=np.full(p, np.nan),
        camera=None, mirrored=False, swapped=False, joint_names=library.joint_names,
        joints3d=np.full((j, 3), np.nan), joints2d=np.full((j, 2), np.nan), joints_cam=np.full((j, 3), np.nan),
        ambiguity=np.nan, mirror_ambiguity=np.nan, runner_up=None, residual=conf.residual,
        smoothing=conf.smoothing, query_frame=scores.clicks.frame, clip=clip, index_used=scores.index_used,
        rows_scored=scores.rows_scored)


def _failure_summary(reasons: tuple[str, ...]) -> str:
    """``"no teaching frame could be fitted: 40 x missing joint in teaching frame, ..."``."""
    if not reasons:
        return "no teaching frame could be fitted: the teaching set is empty"
    counts = collections.Counter(reasons).most_common()
    return "no teaching frame could be fitted: " + ", ".join(f"{n} x {r}" for r, n in counts)

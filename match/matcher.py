"""Scoring every teaching frame against one broadcast frame's clicks, smoothing, and choosing the best.

``e_n = sum_k e'_k`` per teaching frame from :func:`match.viewpoint.fit_viewpoint`, then (paper) the 3-tap mean
``e_w(n) = (e(n-1) + e(n) + e(n+1)) / 3`` within each motion, and ``n* = argmin e_w``. Failed fits score +inf and
never win.
"""

from __future__ import annotations

import collections
import logging

import numpy as np

from capture.errors import InputError
from capture.skeleton import PARTS_4, LimbPart
from match.residuals import build_targets
from match.result import Clicks, MatchResult, WeakPerspectiveCamera
from match.viewpoint import FitOptions, ViewpointFit, fit_viewpoint
from teaching.library import Library

log = logging.getLogger(__name__)

SMOOTHING = ("3tap", "none")
#: The paper's settings: the 4 parts (upper arms, thighs), the line residual and 3-tap smoothing.
PAPER_PRESET = {"parts": PARTS_4, "residual": "line", "smoothing": "3tap"}
#: Frames within this many library rows of the choice (same motion) do not count as rivals for ``ambiguity``.
AMBIGUITY_WINDOW = 3


def smooth_scores(e: np.ndarray, motion_index: np.ndarray, smoothing: str = "3tap") -> np.ndarray:
    """Smooth per-frame scores over neighbouring teaching frames, never across a motion boundary.

    Args:
        e: ``(N,)`` scores, pixels; +inf (or NaN) marks a failed frame.
        motion_index: ``(N,)`` motion of each frame, frames grouped motion after motion.
        smoothing: ``"3tap"`` (mean of the finite taps among n-1, n, n+1 of the same motion) or ``"none"``.

    Returns:
        ``(N,)`` smoothed scores; a failed centre stays +inf.
    """
    if smoothing not in SMOOTHING:
        raise ValueError(f"smoothing must be one of {SMOOTHING}, got {smoothing!r}")
    e = np.where(np.isfinite(e), e, np.inf)
    if smoothing == "none" or len(e) == 0:
        return e.copy()
    motion = np.asarray(motion_index)
    pad_e = np.concatenate([[np.inf], e, [np.inf]])
    pad_m = np.concatenate([[-1], motion, [-1]])
    taps = np.stack([pad_e[:-2], e, pad_e[2:]])                       # (3, N)
    same = np.stack([pad_m[:-2] == motion, np.ones(len(e), bool), pad_m[2:] == motion])
    use = same & np.isfinite(taps)
    mean = np.where(use, taps, 0.0).sum(0) / np.maximum(use.sum(0), 1)
    return np.where(np.isfinite(e), mean, np.inf)


def ambiguity(e_w: np.ndarray, motion_index: np.ndarray, best: int, window: int = AMBIGUITY_WINDOW) -> float:
    """Runner-up ``e_w`` outside ``best +- window`` frames (same motion) divided by ``e_w[best]``; >= 1.

    inf when there is no finite runner-up (or the best is exactly 0 and the runner-up is not).
    """
    rows = np.arange(len(e_w))
    near = (motion_index == motion_index[best]) & (np.abs(rows - best) <= window)
    rivals = e_w[~near & np.isfinite(e_w)]
    if rivals.size == 0:
        return np.inf
    runner, top = rivals.min(), e_w[best]
    if top == 0:
        return 1.0 if runner == 0 else np.inf
    return float(runner / top)


def match_clicks(library: Library, clicks: Clicks, *, parts: tuple[LimbPart, ...] = PARTS_4,
                 residual: str = "line", smoothing: str = "3tap", options: FitOptions = FitOptions()) -> MatchResult:
    """Fit every teaching frame to the clicks and return the best one (paper §3, vectorised over frames).

    Args:
        library: N teaching frames ``(N, J, 3)`` metres, concatenated over motions.
        clicks: one broadcast frame's clicked joints, pixels.
        parts: limb parts to use, ``PARTS_4`` (paper) or ``PARTS_8``; a part counts when both joints are clicked.
        residual: ``"line"`` (paper: distance to the clicked centreline) or ``"point"`` (joint to joint).
        smoothing: ``"3tap"`` (paper) or ``"none"``.
        options: the viewpoint fit's settings.

    Returns:
        A :class:`MatchResult`; ``ok=False`` with a reason when no teaching frame could be fitted.

    Raises:
        InputError: fewer than 3 usable parts, or clicked joints the teaching set does not have.
        ValueError: unknown ``residual`` or ``smoothing``.
    """
    if smoothing not in SMOOTHING:
        raise ValueError(f"smoothing must be one of {SMOOTHING}, got {smoothing!r}")
    targets = build_targets(clicks, tuple(parts), residual)
    absent = [j for j in targets.joint_names if j not in library.joint_names]
    if absent:
        raise InputError(f"teaching set has no joints {absent}; it has {list(library.joint_names)}")
    cols = [library.joint_names.index(j) for j in targets.joint_names]
    fit = fit_viewpoint(library.xyz[:, cols], targets, options)
    e_w = smooth_scores(fit.e, library.motion_index, smoothing)
    settings = dict(residual=residual, smoothing=smoothing, query_frame=clicks.frame, part_names=targets.part_names)
    if len(e_w) == 0 or not np.isfinite(e_w).any():
        return _failed(library, fit, e_w, _failure_summary(fit.reasons), settings)
    best = int(np.argmin(e_w))
    log.debug("clicks frame %d: library row %d, e_w %.3g px", clicks.frame, best, e_w[best])
    return _chosen(library, fit, e_w, best, settings)


def _chosen(library: Library, fit: ViewpointFit, e_w: np.ndarray, best: int, settings: dict) -> MatchResult:
    """MatchResult for library row ``best``."""
    camera = WeakPerspectiveCamera(fit.R[best], fit.scale_px_per_m[best], fit.t_px[best])
    xyz = library.xyz[best]
    return MatchResult(
        ok=True, reason="", motion=library.motion_names[library.motion_index[best]],
        frame=int(library.frame_index[best]), library_index=best, score=float(e_w[best]), e=fit.e, e_w=e_w,
        frame_reasons=fit.reasons, part_residuals_px=fit.part_rms_px[best], camera=camera,
        mirrored=bool(fit.mirrored[best]), joint_names=library.joint_names, joints3d=xyz,
        joints2d=camera.project(xyz), joints_cam=camera.to_camera(xyz),
        ambiguity=ambiguity(e_w, library.motion_index, best), **settings)


def _failed(library: Library, fit: ViewpointFit, e_w: np.ndarray, reason: str, settings: dict) -> MatchResult:
    """Falsy MatchResult when no teaching frame could be fitted."""
    j, p = len(library.joint_names), len(settings["part_names"])
    return MatchResult(
        ok=False, reason=reason, motion="", frame=-1, library_index=-1, score=np.inf, e=fit.e, e_w=e_w,
        frame_reasons=fit.reasons, part_residuals_px=np.full(p, np.nan), camera=None, mirrored=False,
        joint_names=library.joint_names, joints3d=np.full((j, 3), np.nan), joints2d=np.full((j, 2), np.nan),
        joints_cam=np.full((j, 3), np.nan), ambiguity=np.nan, **settings)


def _failure_summary(reasons: tuple[str, ...]) -> str:
    """``"no teaching frame could be fitted: 40 x missing joint in teaching frame, ..."``."""
    if not reasons:
        return "no teaching frame could be fitted: the teaching set is empty"
    counts = collections.Counter(reasons).most_common()
    return "no teaching frame could be fitted: " + ", ".join(f"{n} x {r}" for r, n in counts)

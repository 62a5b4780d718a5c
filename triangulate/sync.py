"""Camera sync from the subject's motion: per-camera time offsets to sub-frame precision.

1. **Coarse** (whole frames): each camera's 2D joint speeds are correlated with the reference camera's over
   lags within ``max_offset_frames``, as Pose2Sim does; robust to missing joints (each joint's speed is scaled
   by its median, then averaged over the joints seen). This only seeds step 2: on the Pose2Sim demo it is off
   by up to 4 frames.
2. **Refined** (sub-frame): the multi-view reprojection error. Every camera's track is read at the reference
   frames' moments minus its offset through a local-linear Gaussian kernel
   (:func:`~triangulate.resample.resample_gaussian`, whose noise does not depend on the phase between frames,
   so no offset is favoured for averaging noise away); the joints are triangulated (DLT over observations
   with score >= ``min_score``), each camera's mean residual per joint is removed (a calibration error, not
   a time error), and the objective is the mean Huber loss of the pixel errors over all cameras. Every
   observation's weight varies continuously with the offsets, so the objective has no jumps. A whole-frame
   coordinate search over the full range (each camera alone, then all together against the reference) finds
   the basin, then damped Newton steps on all offsets jointly (finite differences) the minimum.
3. **How sure**: a cluster-robust sandwich ``H^-1 S H^-1`` (``S``: covariance of the gradient summed over
   ~0.25 s time blocks) gives each offset's standard deviation; ``confidence`` is the probability of being
   within half a frame under that spread. An offset is *ambiguous* (logged as a warning, ``ambiguous: true``
   in the JSON) when the standard deviation exceeds ``max_uncertainty_frames`` or the objective is not convex
   there (flat), the whole-frame scan has a second minimum nearly as deep (multi-peaked), the subject barely
   moves in that camera, or the offset is at the edge of the searched range.

Frame rates may differ between cameras (60 and 59.94, 30 and 60): every camera is read at its own times
(``k / fps`` or its timestamps), so offsets are times, reported in seconds and in the camera's frames.
Conventions and the JSON are in :mod:`triangulate.offsets`.
"""

from __future__ import annotations

import logging
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from base.arrays import evenly_spaced
from base.errors import InputError
from capture.cameras.group import CameraGroup
from capture.keypoints.tracks2d import Tracks2D
from triangulate.config import PLAIN_DLT, SyncConfig
from triangulate.dlt import dlt_points
from triangulate.observations import Observations
from triangulate.offsets import CameraOffset, SyncResult
from triangulate.resample import frame_times, resample_gaussian

log = logging.getLogger(__name__)

_FD_FRAMES = 0.05           # finite-difference step of the Newton refinement, frames
_BLOCK_S = 0.25              # time blocks of the uncertainty estimate, seconds
_MAX_BLOCKS = 20
_MIN_COVERAGE, _FULL_COVERAGE = 0.5, 0.9   # a resampled observation's weight ramps from 0 to 1 between these
_SECOND_MINIMUM = 0.15       # a second whole-frame minimum within this share of the scan's depth: multi-peaked
_MIN_DEPTH = 0.5             # a whole-frame scan shallower than this (see _scan_shape) is flat
_DISAGREE_FRAMES = 1.5       # speed correlation vs reprojection error: worth a note


@dataclass(frozen=True, eq=False)
class _Camera:
    name: str
    xy: np.ndarray       # (F, J, 2)
    score: np.ndarray    # (F, J)
    times: np.ndarray    # (F,) seconds, the camera's own clock
    fps: float


def _cameras(tracks: Tracks2D, fps, times) -> list[_Camera]:
    fps = fps if isinstance(fps, Mapping) else {n: (tracks.fps if fps is None else fps) for n in tracks.camera_names}
    times = times or {}
    out = []
    for c, name in enumerate(tracks.camera_names):
        rate = float(fps.get(name, tracks.fps))
        if not (math.isfinite(rate) and rate > 0):
            raise ValueError(f"fps of camera {name!r}: expected a positive frame rate, got {rate}")
        out.append(_Camera(name, tracks.xy[c], tracks.score[c], frame_times(tracks.n_frames, rate, times.get(name)),
                           rate))
    return out


def _speed(cam: _Camera, sigma_s: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Times ``(F-1,)``, the joint-averaged 2D speed ``(F-1,)`` (each joint scaled by its median speed) and
    the median joint speed in pixels per frame (over 0.1 s)."""
    smooth = resample_gaussian(cam.xy, cam.score, cam.times, cam.times, sigma_s)[0]
    step = np.linalg.norm(np.diff(smooth, axis=0), axis=-1)                   # (F-1, J) px per frame
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # joints never seen give all-NaN slices: NaN, handled
        scaled = step / np.nanmedian(step, axis=0)
        signal = np.nanmean(np.where(np.isfinite(scaled), scaled, np.nan), axis=1)
        lag = max(1, round(0.1 * cam.fps))                # over 0.1 s, so that noise barely counts as motion
        moved = np.linalg.norm(smooth[lag:] - smooth[:-lag], axis=-1) / lag
        motion = float(np.nanmedian(np.nanmean(moved, axis=1))) if moved.size else math.nan
    return 0.5 * (cam.times[1:] + cam.times[:-1]), signal, motion


def _correlate(ref: tuple, cam: tuple, lags_s: np.ndarray, min_overlap: int) -> np.ndarray:
    """Pearson correlation of the reference speed with the camera's at each lag; NaN with too little overlap."""
    t_ref, s_ref = ref[:2]
    t_cam, s_cam = cam[:2]
    out = np.full(len(lags_s), np.nan)
    for i, lag in enumerate(lags_s):
        s = np.interp(t_ref - lag, t_cam, s_cam, left=np.nan, right=np.nan)
        ok = np.isfinite(s) & np.isfinite(s_ref)
        if ok.sum() >= min_overlap and np.std(s[ok]) > 0 and np.std(s_ref[ok]) > 0:
            out[i] = np.corrcoef(s[ok], s_ref[ok])[0, 1]
    return out


class _Objective:
    """The mean Huber loss of all cameras' reprojection errors as a function of the offsets (seconds)."""

    def __init__(self, cameras: CameraGroup, streams: list[_Camera], grid: np.ndarray, conf: SyncConfig,
                 sigma_s: float):
        self.cameras, self.grid, self.sigma_s = cameras, grid, sigma_s
        # observations below the score gate are dropped before resampling, so that no observation switches
        # on or off as an offset moves; each resampled one weighs by how much of the kernel was observed
        self.tracks = [(s.times, np.where((s.score >= conf.min_score)[..., None], s.xy, np.nan), s.score)
                       for s in streams]
        self.huber_px = 1.0
        self._cache: dict = {}
        self._single = [cameras.subset([c]) for c in range(len(cameras))]

    def _sample(self, c: int, offset_s: float):
        """Camera ``c`` at the grid's moments: ``(Q, J, 2)`` pixels, ``(Q, J)`` weights in [0, 1] and ``(Q, J,
        2)`` undistorted normalised coordinates (0 where the weight is 0). Kept per (camera, offset): a search
        moves one camera at a time, so the others' samples (and their undistortion) are reused."""
        key = (c, float(offset_s))
        if key not in self._cache:
            if len(self._cache) > 64 * len(self.tracks):
                self._cache.clear()
            times, xy, score = self.tracks[c]
            xy, _, coverage = resample_gaussian(xy, score, times, self.grid - offset_s, self.sigma_s,
                                                min_coverage=_MIN_COVERAGE)
            weight = np.clip((coverage - _MIN_COVERAGE) / (_FULL_COVERAGE - _MIN_COVERAGE), 0.0, 1.0)
            u = self._single[c].undistort(xy[None])[0]
            w = np.where(np.isfinite(u).all(-1), weight, 0.0)    # as triangulate.observations.prepare does
            self._cache[key] = xy, w, np.where(w[..., None] > 0, u, 0.0)
        return self._cache[key]

    def errors(self, offsets_s: np.ndarray, debias: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """``(C, Q, J)`` pixel errors (0 where unused) and ``(C, Q, J)`` weights of the observations (0: unused).

        With ``debias`` each camera's mean residual of each joint over the frames is removed first: a
        calibration error moves a joint's projection by a nearly constant amount while the subject stays in
        place, and a time shift could trade against it (on the Pose2Sim demo the plain error put camera 3 at
        -1.75 frames; with the bias removed, at 0). A wrong offset leaves a residual that follows the joint's
        velocity, which does not average out.
        """
        samples = [self._sample(c, o) for c, o in enumerate(offsets_s)]
        xy = np.stack([s[0] for s in samples])
        w = np.stack([s[1] for s in samples])
        # the plain DLT of triangulate(cameras, xy, w, PLAIN_DLT), on the cached undistorted samples
        obs = Observations(np.stack([s[2] for s in samples], axis=-2).reshape(-1, len(samples), 2),
                           np.moveaxis(w, 0, -1).reshape(-1, len(samples)), w.shape[1:])
        X = dlt_points(self.cameras, obs, PLAIN_DLT.min_cameras).reshape(w.shape[1:] + (3,))
        residual = self.cameras.project(X) - xy
        # a point counts as much as its second-best observation: it vanishes (NaN) when that one's weight
        # reaches 0, and would otherwise take its other observations out of the objective in a jump
        w = np.where(np.isfinite(residual).all(-1), w * np.sort(w, axis=0)[-2], 0.0)
        residual = np.where(w[..., None] > 0, residual, 0.0)
        if debias:
            mean = (w[..., None] * residual).sum(1, keepdims=True) / np.maximum(w.sum(1), 1e-12)[:, None, :, None]
            residual = residual - mean
        return np.linalg.norm(residual, axis=-1) * (w > 0), w

    def per_frame(self, offsets_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(Q,)`` weighted sums of the Huber loss and ``(Q,)`` sums of the weights."""
        err, w = self.errors(offsets_s)
        h = self.huber_px
        loss = np.where(err <= h, err * err, 2 * h * err - h * h) * w
        return loss.sum((0, 2)), w.sum((0, 2))

    def mean(self, offsets_s: np.ndarray) -> float:
        loss, count = self.per_frame(offsets_s)
        return float(loss.sum() / count.sum()) if count.sum() else math.inf


def _with(offsets: np.ndarray, c: int, value: float) -> np.ndarray:
    out = offsets.copy()
    out[c] = value
    return out


def _whole_frame_search(obj: _Objective, offsets: np.ndarray, others: list[int], lags_s: np.ndarray,
                        sweeps: int) -> np.ndarray:
    """Whole-frame offsets by coordinate search: each camera in turn at the lag (of ``lags_s``) that
    minimises the objective with the others fixed, then all of them shifted together against the reference
    (one camera at a time cannot leave a state where all are off by the same frame), until nothing changes."""
    moves = [[c] for c in others] + ([others] if len(others) > 1 else [])
    for _ in range(sweeps):
        changed = False
        for cams in moves:
            moved = np.isin(np.arange(len(offsets)), cams)
            base = offsets[cams[0]] if len(cams) == 1 else 0.0
            trials = [np.where(moved, offsets + lag - base, offsets) for lag in lags_s]
            trials = [t for t in trials if np.abs(t).max() <= lags_s[-1] + 1e-12]   # stay in the searched range
            values = np.array([obj.mean(t) for t in trials])
            best = int(np.argmin(values))
            if values[best] < obj.mean(offsets):
                offsets, changed = trials[best], True
        if not changed:
            break
    return offsets


def _derivatives(obj: _Objective, offsets: np.ndarray, others: list[int], h_s: float):
    """Finite-difference gradient ``(K,)`` and Hessian ``(K, K)`` of the mean objective over the K offsets
    ``others``, and the per-frame gradient ``(Q, K)`` whose sum over frames is the gradient."""
    loss0, count0 = obj.per_frame(offsets)
    n = max(count0.sum(), 1)
    k = len(others)
    f0 = loss0.sum() / n
    plus, minus = [], []
    for c in others:
        plus.append(obj.per_frame(_with(offsets, c, offsets[c] + h_s))[0] / n)
        minus.append(obj.per_frame(_with(offsets, c, offsets[c] - h_s))[0] / n)
    per_frame = np.stack([(p - m) / (2 * h_s) for p, m in zip(plus, minus)], axis=1)
    H = np.zeros((k, k))
    for i in range(k):
        H[i, i] = (plus[i].sum() - 2 * f0 + minus[i].sum()) / h_s ** 2
        for j in range(i + 1, k):
            corners = [obj.mean(_with(_with(offsets, others[i], offsets[others[i]] + a * h_s), others[j],
                                      offsets[others[j]] + b * h_s)) for a, b in ((1, 1), (1, -1), (-1, 1), (-1, -1))]
            H[i, j] = H[j, i] = (corners[0] - corners[1] - corners[2] + corners[3]) / (4 * h_s ** 2)
    return per_frame.sum(0), H, per_frame


def _newton(obj: _Objective, offsets: np.ndarray, others: list[int], dt_ref: float, iterations: int = 8):
    """Joint refinement of the offsets ``others`` by damped Newton steps (at most half a frame each)."""
    h_s = dt_ref * _FD_FRAMES
    f = obj.mean(offsets)
    for _ in range(iterations):
        g, H, _ = _derivatives(obj, offsets, others, h_s)
        lam = max(0.0, -np.linalg.eigvalsh(H).min()) + 1e-9 * (abs(np.trace(H)) + 1.0)
        step = -np.linalg.solve(H + lam * np.eye(len(others)), g)
        step *= min(1.0, 0.5 * dt_ref / max(np.abs(step).max(), 1e-300))
        for _ in range(6):
            trial = offsets.copy()
            trial[others] += step
            f_trial = obj.mean(trial)
            if f_trial < f:
                break
            step = step / 2
        else:
            break
        offsets, f = trial, f_trial
        if np.abs(step).max() < 1e-3 * dt_ref:
            break
    return offsets


def _sandwich_sd(per_frame: np.ndarray, H: np.ndarray, n_blocks: int) -> np.ndarray:
    """``(K,)`` standard deviations of the offsets (seconds): ``H^-1 S H^-1`` with ``S`` the covariance of
    the gradient's sums over ``n_blocks`` consecutive time blocks (a cluster-robust sandwich); inf where the
    objective is not convex."""
    k = H.shape[0]
    if n_blocks < 3 or not np.all(np.linalg.eigvalsh(H) > 0):
        return np.full(k, math.inf)
    edges = np.linspace(0, len(per_frame), n_blocks + 1).astype(int)
    blocks = np.stack([per_frame[a:b].sum(0) for a, b in zip(edges[:-1], edges[1:])])
    blocks -= blocks.mean(0)
    S = n_blocks / (n_blocks - 1) * blocks.T @ blocks
    Hinv = np.linalg.inv(H)
    return np.sqrt(np.clip(np.diag(Hinv @ S @ Hinv), 0, None))


def _scan_shape(whole: np.ndarray) -> tuple[float, float]:
    """The whole-frame scan's depth, ``(median - min) / min`` (about 0.05 for a still subject, 4-40 for the
    Pose2Sim demo and synthetic swings), and how deep its best other local minimum (2+ frames away) is as a
    share of that depth (0: as deep as the best; 1: no other minimum). NaN where the scan is empty."""
    ok = np.isfinite(whole)
    if ok.sum() < 3:
        return math.nan, math.nan
    best = int(np.nanargmin(whole))
    depth = np.nanmedian(whole) - whole[best]
    ratio = depth / whole[best] if whole[best] > 0 else math.inf
    inner = np.arange(1, len(whole) - 1)
    is_min = ok[inner] & (whole[inner] < whole[inner - 1]) & (whole[inner] < whole[inner + 1])
    others = [i for i in inner[is_min] if abs(i - best) >= 2]
    if not others or not depth > 0:
        return float(ratio), 1.0
    return float(ratio), float(min(1.0, min((whole[i] - whole[best]) / depth for i in others)))


def _grid(ref: _Camera, max_frames: int) -> np.ndarray:
    """The reference frames' times the objective is evaluated at: frames where the reference sees anything."""
    seen = np.flatnonzero(np.isfinite(ref.xy).all(-1).any(-1))
    return ref.times[seen[evenly_spaced(len(seen), max_frames)]]


def _verdict(stream: _Camera, offset_s: float, whole: np.ndarray, coarse_s: float, corr: float, motion: float,
             sd_s: float, dt_ref: float, conf: SyncConfig) -> CameraOffset:
    sd_frames = sd_s * stream.fps
    reasons = []
    if not motion >= conf.min_motion_px:
        reasons.append(f"too little motion ({motion:.2f} px per frame)")
    if not sd_frames <= conf.max_uncertainty_frames:
        reasons.append(f"flat objective (uncertainty {sd_frames:.2f} frames)")
    depth, second = _scan_shape(whole)
    if not depth >= _MIN_DEPTH:
        reasons.append(f"flat reprojection error over the searched range (depth {depth:.2f})")
    elif second < _SECOND_MINIMUM:
        reasons.append("the reprojection error has a second minimum nearly as deep")
    if abs(coarse_s - offset_s) > _DISAGREE_FRAMES * dt_ref:
        log.info("camera %s: the speed correlation said %+.0f frames, the reprojection error %+.2f", stream.name,
                 coarse_s * stream.fps, offset_s * stream.fps)
    if abs(offset_s) > (conf.max_offset_frames - 1) * dt_ref:
        reasons.append("at the edge of the searched range (raise max_offset_frames)")
    confidence = math.erf(0.5 / (math.sqrt(2) * sd_frames)) if sd_frames > 0 else 1.0
    return CameraOffset(stream.name, stream.fps, float(offset_s), float(confidence), float(sd_frames),
                        float(coarse_s * stream.fps), float(corr), float(motion), bool(reasons),
                        "; ".join(reasons) or None)


def _median_error(obj: _Objective, offsets: np.ndarray, debias: bool = False) -> float:
    err, w = obj.errors(offsets, debias)
    return float(np.median(err[w > 0])) if (w > 0).any() else math.nan


def _coarse(streams: list[_Camera], r: int, others: list[int], lags_s: np.ndarray, sigma_s: float,
            min_overlap: int) -> tuple[np.ndarray, np.ndarray, list[float]]:
    """Whole-frame offsets ``(C,)`` from the speed correlation, its peak values ``(C,)`` and each camera's motion."""
    speeds = [_speed(s, sigma_s) for s in streams]
    coarse, corr = np.zeros(len(streams)), np.ones(len(streams))
    for c in others:
        cc = _correlate(speeds[r], speeds[c], lags_s, min_overlap)
        best = int(np.nanargmax(cc)) if np.isfinite(cc).any() else len(lags_s) // 2
        coarse[c], corr[c] = lags_s[best], cc[best]
    return coarse, corr, [s[2] for s in speeds]


def sync_tracks(cameras: CameraGroup, tracks: Tracks2D, conf: SyncConfig | None = None, *,
                fps: float | Mapping[str, float] | None = None,
                times: Mapping[str, np.ndarray] | None = None) -> SyncResult:
    """Each camera's time offset relative to the reference camera, from the subject's motion (module docstring).

    Args:
        cameras: the calibrated cameras (a superset of the tracks' cameras, matched by name).
        tracks: ``(C, F, J, 2)`` one person per camera, frame ``k`` of every camera at its own time
            ``k / fps`` (not yet synchronised); C >= 2.
        conf: the ``[sync]`` settings.
        fps: frame rate of every camera, or ``{camera: fps}`` (default ``tracks.fps``).
        times: ``{camera: (F,) seconds}`` capture timestamps that replace ``k / fps``.

    Returns:
        :class:`~triangulate.offsets.SyncResult`: offsets (the reference's is 0), confidences, warnings.
        Ambiguous offsets are also logged as warnings.

    Raises:
        InputError: fewer than 2 cameras, cameras the calibration lacks, an unknown reference, too few frames.
    """
    conf = conf or SyncConfig()
    names = tracks.camera_names
    missing = [c for c in names if c not in cameras.names]
    if len(names) < 2 or missing:
        raise InputError(f"sync needs 2+ cameras of the calibration; tracks have {list(names)}, the calibration "
                         f"{list(cameras.names)}")
    reference = conf.reference or names[0]
    if reference not in names:
        raise InputError(f"reference camera {reference!r} is not among the tracks' cameras {list(names)}")
    streams, r = _cameras(tracks, fps, times), names.index(reference)
    others = [c for c in range(len(names)) if c != r]
    sigma_s = conf.smoothing_frames / min(s.fps for s in streams)
    dt_ref = 1.0 / streams[r].fps
    grid = _grid(streams[r], conf.max_frames)
    if len(grid) < 10:
        raise InputError(f"sync needs the reference camera {reference!r} to see the subject in 10+ frames, "
                         f"it does in {len(grid)}")
    lags_s = np.arange(-int(conf.max_offset_frames), int(conf.max_offset_frames) + 1) * dt_ref
    coarse, corr, motion = _coarse(streams, r, others, lags_s, sigma_s, max(10, len(grid) // 4))
    obj = _Objective(cameras.subset(names), streams, grid, conf, sigma_s)
    unsynced = _median_error(obj, np.zeros(len(names)))
    obj.huber_px = max(1.0, 2.0 * _median_error(obj, coarse, debias=True))
    with tqdm(total=2, desc="syncing cameras", unit="stage", disable=None, leave=False) as bar:
        offsets = _whole_frame_search(obj, coarse.copy(), others, lags_s, conf.sweeps)
        bar.update()
        offsets = _newton(obj, offsets, others, dt_ref)
        bar.update()
    _, H, per_frame = _derivatives(obj, offsets, others, dt_ref * _FD_FRAMES)
    span = grid[-1] - grid[0]
    n_blocks = int(min(_MAX_BLOCKS, span // _BLOCK_S))
    sd = dict(zip(others, _sandwich_sd(per_frame, H, n_blocks)))
    result = []
    for c, stream in enumerate(streams):
        if c == r:
            result.append(CameraOffset(stream.name, stream.fps, 0.0, motion_px=motion[c]))
            continue
        whole = np.array([obj.mean(_with(offsets, c, offsets[c] + lag)) for lag in lags_s])
        result.append(_verdict(stream, float(offsets[c]), whole, coarse[c], corr[c], motion[c], sd[c], dt_ref,
                               conf))
    for cam in result:
        if cam.ambiguous:
            log.warning("camera %s: offset %+.2f frames is ambiguous: %s", cam.name, cam.offset_frames, cam.warning)
    details = {"huber_px": obj.huber_px, "median_reproj_px_unsynced": unsynced,
               "median_reproj_px": _median_error(obj, offsets), "frames_evaluated": int(len(grid)),
               "uncertainty_blocks": n_blocks}
    return SyncResult(reference, tuple(result), details)

"""Triangulating points: the front door (:func:`triangulate`) and reprojection errors.

:func:`triangulate` picks the plain weighted DLT (:mod:`triangulate.dlt`), DLT + Gauss-Newton, or the robust
camera selection (:mod:`triangulate.robust`); both of those build on :mod:`triangulate.dlt`.
"""

from __future__ import annotations

import numpy as np

from base.errors import ShapeError
from capture.cameras.group import CameraGroup
from triangulate.chunks import Doubtful, _inf_unseen, _linear, dlt_chunk, refine_chunk, robust_chunk, settle
from triangulate.config import TriangulateConfig
from triangulate.observations import check_xy
from triangulate.parallel import chunk_pools, run, thread_count
from triangulate.planar import prepare_planar, residuals, scratch, scratch_pool
from triangulate.robust import gate_from_errors

_CHUNK = 8192     # most points solved at once: the (C, 8192) rows of triangulate.planar stay in the L2 cache
_SPLIT = 4096     # a batch of this many points or more is solved in at least two chunks (two threads)
_WHOLE = 32768    # a batch of at most this many points has its noise gate measured on all of them
_SAMPLE = 16384   # points the noise gate of a larger batch is measured on (evenly spaced)
_SETTLE = 32768   # doubtful points collected over chunks before they are settled together (bounded memory)
_DOUBTFUL_SHARE = 20  # chunks' points per doubtful point assumed when sizing a window of _SETTLE


def triangulate(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray | None = None,
                conf: TriangulateConfig | None = None) -> np.ndarray:
    """Triangulate 2D observations by the confidence-weighted linear DLT, as ``conf`` says.

    Each observation is undistorted to normalised coordinates; the weighted DLT is solved in closed form for
    the whole batch at once. ``conf.gauss_newton_iters`` steps then refine it on the pixel reprojection error
    (the maximum-likelihood point for Gaussian pixel noise of std ``1 / score``), and ``conf.robust`` drops
    cameras that disagree by more than the gate (:func:`triangulate.robust.triangulate_robust`; by default
    ``gate_sigmas`` times each camera's measured noise per joint, the last batch axis).
    ``TriangulateConfig(robust=False, gauss_newton_iters=0)`` is the plain DLT.

    The points are solved in chunks of ``_CHUNK`` (a batch of at most ``_WHOLE`` in one), so the cost is linear
    in their number; the noise gate of a larger batch is measured once for all chunks, on an evenly spaced
    sample of whole rows (all joints) of at most ``_SAMPLE`` points.

    Args:
        cameras: the C calibrated cameras.
        xy: ``(C, ..., 2)`` pixels; NaN marks a missing observation.
        score: ``(C, ...)`` confidences >= 0 (weights); default all 1. Zero weight means unused.
        conf: the ``[triangulate]`` table (None: its defaults, robust with one Gauss-Newton step); its
            ``min_cameras``, ``robust``, the gate settings and ``gauss_newton_iters`` are used.

    Returns:
        ``(..., 3)`` world points, metres; NaN where fewer than ``min_cameras`` (consistent) cameras saw the point.

    Raises:
        ShapeError: ``xy`` or ``score`` does not match the cameras.
    """
    conf = TriangulateConfig() if conf is None else conf
    xy, score = check_xy(cameras, xy, score)
    c, batch = len(cameras), xy.shape[1:-1]
    joints = batch[-1] if len(batch) >= 2 else 1
    rows_xy, rows_score = xy.reshape(c, -1, joints, 2), score.reshape(c, -1, joints)
    out = np.empty((rows_xy.shape[1], joints, 3))
    parts = _chunks(rows_xy.shape[1], joints)
    threads = thread_count(conf.threads)
    noise = conf.robust and conf.gate == "noise"
    if noise and len(parts) > 1 and out[..., 0].size <= _WHOLE:
        _whole_batch(cameras, rows_xy, rows_score, conf, parts, threads, out)
        return out.reshape(batch + (3,))
    gate = None
    if noise and len(parts) > 1:                                    # one gate for all the chunks
        every = -(-out[..., 0].size // _SAMPLE)
        gate = _sample_gate(cameras, rows_xy[:, ::every], rows_score[:, ::every], conf, threads)

    def task(rows: slice) -> list:
        found = []
        with scratch_pool():
            out[rows] = _solve(cameras, rows_xy[:, rows], rows_score[:, rows], conf, gate, found)
        return found

    window = max(1, _SETTLE * _DOUBTFUL_SHARE // max(parts[0].stop * joints, 1))
    for first in range(0, len(parts), window):                     # doubtful points settled per window
        group = parts[first:first + window]
        _settle(cameras, [d for found in run(task, group, threads) for d in found],
                [rows.start * joints for rows in group], conf, out)
    return out.reshape(batch + (3,))


def _chunks(n_rows: int, joints: int) -> list[slice]:
    """The rows of each chunk: as many chunks as ``_CHUNK`` points take, and at least two from ``_SPLIT``
    points (two threads), in equal parts; a function of the batch's shape alone (module docstring of
    :mod:`triangulate.parallel`)."""
    points = n_rows * joints
    count = max(-(-points // _CHUNK), 2 if points >= _SPLIT else 1, 1)
    per = max(1, -(-n_rows // count))
    return [slice(start, min(start + per, n_rows)) for start in range(0, n_rows, per)]


def _settle(cameras, found: list, offsets: list, conf, out: np.ndarray) -> None:
    """The doubtful points of chunks starting at flat ``offsets`` (one list of parts per chunk) into ``out``."""
    parts = [(d, o) for d, o in zip(found, offsets) if len(d.idx)]
    if parts:
        d = Doubtful.concat([p for p, _ in parts], [o for _, o in parts])
        with scratch_pool():
            out.reshape(-1, 3)[d.idx] = settle(cameras, d, conf)


def _sample_gate(cameras, xy, score, conf, threads) -> np.ndarray:
    """The noise gate ``(C, G)`` of the rows ``xy (C, rows, J, 2)``, their all-camera errors computed in chunks."""
    c, rows, joints = score.shape
    parts = _chunks(rows, joints)

    def errors(part: slice) -> np.ndarray:
        with scratch_pool():
            obs = prepare_planar(cameras, xy[:, part].reshape(c, -1, 2), score[:, part].reshape(c, -1))
            return _inf_unseen(_linear(cameras, obs)[2], obs.seen)          # a new array

    err = np.concatenate(run(errors, parts, threads), axis=1)
    return gate_from_errors(err.T, (rows, joints), conf)


def _whole_batch(cameras, xy, score, conf, parts, threads, out) -> None:
    """A batch of at most ``_WHOLE`` points in chunks, its noise gate measured on all of them: each chunk's
    all-camera fit (in a scratch pool of its own, kept until its second half), the gate, then each chunk's
    inliers and Gauss-Newton step, and the doubtful points settled."""
    c, _, joints = score.shape
    with chunk_pools(len(parts)) as pools:
        def linear(i: int):
            rows = parts[i]
            with scratch_pool(pools[i]):
                obs = prepare_planar(cameras, xy[:, rows].reshape(c, -1, 2), score[:, rows].reshape(c, -1))
                X, res, err = _linear(cameras, obs)
                return obs, X, res, err, _inf_unseen(err, obs.seen)

        fits = run(linear, range(len(parts)), threads)
        gate = gate_from_errors(np.concatenate([f[4] for f in fits], axis=1).T, out.shape[:2], conf)

        def finish(i: int):
            rows = parts[i]
            with scratch_pool(pools[i]):
                X, doubtful = _robust_finish(cameras, *fits[i][:4], conf, gate, (rows.stop - rows.start, joints))
                out[rows] = X.reshape(-1, joints, 3)
            return doubtful

        found = run(finish, range(len(parts)), threads)
    _settle(cameras, found, [rows.start * joints for rows in parts], conf, out)


def _robust_finish(cameras, obs, X, res, err, conf, gate, batch):
    """:func:`triangulate.chunks.robust_chunk` after the all-camera fit: ``(n, 3)`` points and the doubtful."""
    from triangulate.robust import joint_groups

    n_seen = obs.seen.sum(0)
    limit = gate[:, joint_groups(batch)[0] % gate.shape[1]] if gate.shape[1] > 1 else \
        np.broadcast_to(gate, err.shape)
    used = np.less_equal(err, limit, out=scratch("used", err.shape, bool))
    used &= obs.seen
    doubtful = Doubtful.of(obs, np.flatnonzero((used.sum(0) < n_seen) & (n_seen >= 2)), limit)
    X = refine_chunk(cameras, X, obs, res, used, conf.gauss_newton_iters, max(conf.min_cameras, 2))
    return X.T, doubtful


def _solve(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray, conf: TriangulateConfig,
           gate: np.ndarray | None, doubtful: list) -> np.ndarray:
    """One chunk ``xy (C, rows, J, 2)`` -> ``(rows, J, 3)``, through :mod:`triangulate.planar`; robust: the
    chunk's doubtful points are appended to ``doubtful`` (rows to replace)."""
    c, batch = len(cameras), xy.shape[1:-1]
    flat_xy, flat_score = xy.reshape(c, -1, 2), score.reshape(c, -1)
    if conf.robust:
        X, chunk_doubtful = robust_chunk(cameras, flat_xy, flat_score, conf, gate, batch)
        doubtful.append(chunk_doubtful)
        return X.reshape(batch + (3,))
    obs = prepare_planar(cameras, flat_xy, flat_score)
    X = dlt_chunk(cameras, obs, conf.min_cameras)
    if conf.gauss_newton_iters > 0:
        used = obs.seen & np.isfinite(X).all(0)
        X = refine_chunk(cameras, X, obs, residuals(cameras, X, obs.x, obs.y, obs.M), used,
                         conf.gauss_newton_iters, conf.min_cameras)
    return X.T.reshape(batch + (3,))


def reprojection_error(cameras: CameraGroup, xyz: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Pixel distance between observations and the projections of ``xyz`` (with distortion).

    Args:
        xyz: ``(..., 3)`` world points, metres.
        xy: ``(C, ..., 2)`` observed pixels.

    Returns:
        ``(C, ...)`` pixels; NaN where either side is missing.
    """
    proj = cameras.project(xyz)
    xy, _ = check_xy(cameras, xy, None)
    if xy.shape != proj.shape:
        raise ShapeError("xy", str(proj.shape), xy.shape)
    return np.linalg.norm(proj - xy, axis=-1)

"""Triangulating points: the front door (:func:`triangulate`) and reprojection errors.

:func:`triangulate` picks the plain weighted DLT (:mod:`triangulate.dlt`), DLT + Gauss-Newton, or the robust
camera selection (:mod:`triangulate.robust`); both of those build on :mod:`triangulate.dlt`.
"""

from __future__ import annotations

import numpy as np

from base.errors import ShapeError
from capture.cameras.group import CameraGroup
from triangulate import kernels
from triangulate.chunks import CHUNK as _CHUNK
from triangulate.chunks import Doubtful, measure_gate, observe, refine_chunk, robust_chunk, settle
from triangulate.config import TriangulateConfig
from triangulate.observations import check_xy
from triangulate.planar import scratch_pool
from triangulate.robust import group_count

_WHOLE = 32768    # a batch of at most this many points is solved as one chunk, its noise gate measured on all
_SAMPLE = 16384   # points the noise gate of a larger batch is measured on (evenly spaced)
_SETTLE = 32768   # doubtful points collected over chunks before they are settled together (bounded memory)


def triangulate(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray | None = None,
                conf: TriangulateConfig | None = None) -> np.ndarray:
    """Triangulate 2D observations by the confidence-weighted linear DLT, as ``conf`` says.

    Each observation is undistorted to normalised coordinates; the weighted DLT is solved in closed form for
    the whole batch at once. ``conf.gauss_newton_iters`` steps then refine it on the pixel reprojection error
    (the maximum-likelihood point for Gaussian pixel noise of std ``1 / score``), and ``conf.robust`` drops
    cameras that disagree by more than the gate (:func:`triangulate.planar_quality.triangulate_robust`; by default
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
    joints = group_count(batch)
    rows_xy, rows_score = xy.reshape(c, -1, joints, 2), score.reshape(c, -1, joints)
    n_rows = rows_xy.shape[1]
    gate = None
    per = max(1, n_rows) if n_rows * joints <= _WHOLE else max(1, _CHUNK // joints)    # 0 rows: no chunk
    out = np.empty((n_rows, joints, 3))
    flat = out.reshape(-1, 3)
    doubtful = []
    kernels.announce(cameras)
    with scratch_pool():
        if conf.robust and conf.gate == "noise" and n_rows > per:     # one gate for all the chunks
            every = -(-n_rows * joints // _SAMPLE)
            sample_xy, sample_score = rows_xy[:, ::every], rows_score[:, ::every]
            gate = measure_gate(cameras, sample_xy.reshape(c, -1, 2), sample_score.reshape(c, -1), conf,
                                sample_xy.shape[1:-1])
        for start in range(0, n_rows, per):
            rows = slice(start, start + per)
            out[rows] = _solve(cameras, rows_xy[:, rows], rows_score[:, rows], conf, gate, doubtful, start * joints)
            last = start + per >= n_rows
            if doubtful and (last or sum(len(d.idx) for d in doubtful) >= _SETTLE):
                d = Doubtful.concat(doubtful)
                flat[d.idx] = settle(cameras, d, conf)
                doubtful.clear()
    return out.reshape(batch + (3,))


def _solve(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray, conf: TriangulateConfig,
           gate: np.ndarray | None, doubtful: list, offset: int) -> np.ndarray:
    """One chunk ``xy (C, rows, J, 2)`` -> ``(rows, J, 3)``, through :mod:`triangulate.planar`; robust: the
    chunk's doubtful points are appended to ``doubtful`` (rows to replace; ``offset``: the chunk's first point
    in the call's flat batch)."""
    c, batch = len(cameras), xy.shape[1:-1]
    flat_xy, flat_score = xy.reshape(c, -1, 2), score.reshape(c, -1)
    if conf.robust:
        X, chunk_doubtful = robust_chunk(cameras, flat_xy, flat_score, conf, gate, batch, offset)
        doubtful.append(chunk_doubtful)
        return X.reshape(batch + (3,))
    obs, X, res, _ = observe(cameras, flat_xy, flat_score, conf.min_cameras, errors=conf.gauss_newton_iters > 0)
    if conf.gauss_newton_iters > 0:
        used = obs.seen & np.isfinite(X).all(0)
        X = refine_chunk(cameras, X, obs, res, used, conf.gauss_newton_iters, conf.min_cameras)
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

"""The default triangulation's per-point kernels in C (``triangulate/_kernels.c``), with the numpy kernels of
:mod:`triangulate.planar` as the fallback.

:func:`triangulate.points.triangulate` spends its time in two steps per chunk: preparing the observations and
solving the all-camera DLT with every observation's error (:func:`linear`), then Gauss-Newton on the chosen
observations (:func:`refine`). numpy computes each as ~200 passes over ``(C, n)`` rows; the C kernel makes the
same computation in blocks of 256 points that stay in the cache, vectorised (4 doubles a vector on CPUs with
AVX2): the two steps 3-5 times faster, the whole call 2.3-3.6 times (``benchmarks/triangulation.py``). The
points agree with the numpy kernels' to round-off and to the pixel metric's 1e-7 (``tests/triangulate/
test_kernels.py`` bounds them within 1e-8 m) and are the same bit for bit from run to run.

The C kernel is built when mitori is installed (``setup.py``; a C compiler and the Python headers are needed). If
it was not built, or the lenses are fisheye, the numpy kernels run instead: the same results, slower; ``-v``
logging says which run. :func:`numpy_only` forces the fallback (tests, benchmarks).
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import logging

import numpy as np

from capture.cameras.group import CameraGroup
from triangulate.planar import Planar, scratch

log = logging.getLogger(__name__)

try:
    from triangulate import _kernels as compiled
except ImportError:  # not built: the numpy kernels serve
    compiled = None

_NUMPY_ONLY = contextvars.ContextVar("numpy_only", default=False)


@contextlib.contextmanager
def numpy_only():
    """Within this block the numpy kernels run even where the C kernel is built."""
    token = _NUMPY_ONLY.set(True)
    try:
        yield
    finally:
        _NUMPY_ONLY.reset(token)


def available(cameras: CameraGroup) -> bool:
    """True where the C kernel serves ``cameras``: it is built, not switched off, and the lenses are pinhole."""
    return compiled is not None and not cameras.fisheye and not _NUMPY_ONLY.get()


def which(cameras: CameraGroup) -> str:
    """``"C"`` or ``"numpy"``: the kernels that triangulate ``cameras``' points here."""
    return "C" if available(cameras) else "numpy"


@functools.cache
def _say(message: str) -> None:
    log.info(message)


def announce(cameras: CameraGroup) -> None:
    """Log (info, ``-v``; once per process) which kernels triangulate ``cameras``' points."""
    if _NUMPY_ONLY.get():
        return
    if compiled is None:
        _say("triangulation kernels: numpy (the C kernel was not built when mitori was installed: the same "
             "results, 2.3-3.6x slower; reinstall where a C compiler and the Python headers are present)")
    elif cameras.fisheye:
        _say("triangulation kernels: numpy for fisheye lenses (the C kernel is pinhole only)")
    else:
        _say("triangulation kernels: C")


@functools.lru_cache(maxsize=8)
def _pack(cameras: CameraGroup) -> np.ndarray:
    """``(C, 28)`` the kernel's camera parameters (see ``_kernels.c``); a camera group is immutable."""
    Ki, K, d = cameras._K_inv, cameras.K, cameras.dist
    out = np.empty((len(cameras), 28))
    out[:, 0:6] = Ki[:, :2, :].reshape(-1, 6)
    out[:, 6:10] = K[:, :2, :2].reshape(-1, 4)
    out[:, 10:15] = d[:, :5]
    out[:, 15] = 3 * d[:, 0] ** 2 - d[:, 1]           # the undistortion's start (PlanarLenses.start2)
    out[:, 16:25] = cameras.R.reshape(-1, 9)
    out[:, 25:28] = cameras.t
    return out


def linear(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray | None, min_cameras: int):
    """``xy (C, n, 2)`` pixels, ``score (C, n)`` (None: ones) -> the observations (:class:`Planar`), their DLT
    points ``(3, n)`` (NaN below ``min_cameras`` cameras) and every observation's pixel error ``(C, n)`` at them
    (NaN where not finite): :func:`triangulate.planar.prepare_planar` then
    :func:`triangulate.chunks.linear_points`. Scratch arrays (see :func:`triangulate.planar.scratch`)."""
    c, n = xy.shape[:2]
    xy = xy if xy.dtype == float else xy.astype(float)
    if score is not None and score.dtype != float:
        score = score.astype(float)
    x, y, w, err = (scratch(name, (c, n)) for name in ("x", "y", "w", "err"))
    M, seen, X = scratch("M", (3, c, n)), scratch("ok", (c, n), bool), scratch("X", (3, n))
    compiled.linear(c, n, _pack(cameras), xy, score, x, y, w, M, seen, X, err, int(min_cameras))
    return Planar(x, y, w, M, seen), X, err


def refine(cameras: CameraGroup, X: np.ndarray, obs: Planar, used: np.ndarray, iterations: int,
           min_cameras: int) -> np.ndarray:
    """``iterations`` Gauss-Newton steps of ``X (3, n)`` on the ``used (C, n)`` observations, NaN where fewer
    than ``min_cameras`` are used or the result is not finite (:func:`triangulate.chunks.refine_chunk`);
    ``X`` is updated in place when it is a contiguous float array, and returned."""
    c, n = obs.w.shape
    X = np.require(X, float, "C")
    X = X if X.flags.writeable else X.copy()
    x, y, w, M = (np.require(v, float, "C") for v in (obs.x, obs.y, obs.w, obs.M))
    compiled.refine(c, n, _pack(cameras), x, y, w, M, np.require(used, bool, "C"), X, int(iterations),
                    int(min_cameras))
    return X

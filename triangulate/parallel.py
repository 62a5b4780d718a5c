"""Threads for the chunks of :func:`triangulate.points.triangulate`: numpy releases the GIL inside its array
operations, so two chunks on two cores run nearly twice as fast as one after the other.

Which points form a chunk depends only on the batch's size, never on the number of threads, so the points
are the same bit for bit whatever that number (tested). The thread pool is kept between calls (starting
threads costs ~0.2 ms a call) and dropped in a forked child, whose copy of it has no threads behind it.
"""

from __future__ import annotations

import contextlib
import os
import threading
from concurrent.futures import ThreadPoolExecutor

_ENV = "MITORI_THREADS"   # the default thread count, where set (mitori run's worker processes share the cores)
_LOCK = threading.Lock()
_POOL: ThreadPoolExecutor | None = None
_SLOTS: list[dict] = []   # chunk-owned scratch pools (planar.scratch_pool's buffers), kept between calls
_SLOTS_BUSY = False
_KEEP_BYTES = 64 << 20


def available_cores() -> int:
    """The cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def thread_count(requested: int) -> int:
    """``requested`` threads, or with 0 the environment's ``MITORI_THREADS`` where it is a positive integer,
    else one per available core."""
    if requested > 0:
        return requested
    value = os.environ.get(_ENV, "")
    return int(value) if value.isdigit() and int(value) > 0 else available_cores()


def run(fn, items, threads: int) -> list:
    """``[fn(item) for item in items]``, on up to ``threads`` threads; results in order, the first exception
    raised as it was."""
    items = list(items)
    threads = min(threads, len(items))
    if threads <= 1:
        return [fn(item) for item in items]
    return list(_pool(threads).map(fn, items))


def _pool(threads: int) -> ThreadPoolExecutor:
    global _POOL
    with _LOCK:
        if _POOL is None or _POOL._max_workers < threads:
            if _POOL is not None:
                _POOL.shutdown(wait=False)
            _POOL = ThreadPoolExecutor(threads, thread_name_prefix="mitori-triangulate")
        return _POOL


@contextlib.contextmanager
def chunk_pools(count: int):
    """``count`` scratch pools (dicts for :func:`triangulate.planar.scratch_pool`), one per chunk whose arrays
    must outlive the other chunks' kernels; kept for the next call (up to 64 MB) unless another call holds
    them, which then gets pools of its own."""
    global _SLOTS_BUSY
    with _LOCK:
        mine = not _SLOTS_BUSY
        _SLOTS_BUSY = _SLOTS_BUSY or mine
    pools = (_SLOTS + [{} for _ in range(count - len(_SLOTS))])[:count] if mine else [{} for _ in range(count)]
    try:
        yield pools
    finally:
        if mine:
            with _LOCK:
                pools += _SLOTS[len(pools):]
                _SLOTS[:] = pools if sum(b.nbytes for p in pools for b in p.values()) <= _KEEP_BYTES else []
                _SLOTS_BUSY = False


def _after_fork() -> None:
    global _POOL, _LOCK, _SLOTS_BUSY
    _POOL, _LOCK, _SLOTS_BUSY = None, threading.Lock(), False


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork)

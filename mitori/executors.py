"""Where independent steps run: in this process, in local worker processes, or on a Dask cluster.

Every step is a deterministic function of its input files, so the outputs are bit-identical whichever
executor runs them; only the wall-clock time differs.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor

from base.errors import ConfigError

log = logging.getLogger(__name__)

_PR_SET_PDEATHSIG = 1     # linux/prctl.h


def _worker_start(parent: int) -> None:
    """In each worker process: die with the parent. A killed ``mitori run`` (SIGKILL, SIGTERM) otherwise left its
    workers alive, still writing outputs that a rerun then raced. On Linux the kernel sends SIGKILL when the parent
    dies (``prctl(PR_SET_PDEATHSIG)``); elsewhere, and for the moment before the prctl, a watchdog thread checks
    that the parent is still there. Ctrl+C is the parent's to handle: the workers ignore SIGINT."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if sys.platform.startswith("linux"):
        import ctypes

        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    if os.getppid() != parent:            # the parent died before the prctl took effect
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(1.0)
    os._exit(1)


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """Cancel pending steps and end the running ones' workers (concurrent.futures has no public way to)."""
    processes = list((getattr(pool, "_processes", None) or {}).values())   # shutdown() forgets them
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        with contextlib.suppress(OSError):
            process.terminate()
    for process in processes:
        process.join(timeout=5)


@contextlib.contextmanager
def open_executor(scheduler: str, workers: int, timeout_s: float):
    """Yield ``submit(callable) -> future``, or None to run in this process.

    Args:
        scheduler: ``"local"`` for worker processes on this machine, or a Dask scheduler address such as
            ``tcp://host:8786`` (requires ``dask[distributed]``).
        workers: local worker processes; 1 runs in this process.
        timeout_s: how long to wait for a Dask scheduler to answer, seconds.

    Raises:
        ConfigError: a Dask address without dask.distributed installed, or a scheduler that cannot be reached.
    """
    if scheduler == "local":
        if workers <= 1:
            yield None
            return
        pool = ProcessPoolExecutor(max_workers=workers, initializer=_worker_start, initargs=(os.getpid(),))
        try:
            yield pool.submit
        except BaseException:       # Ctrl+C, SIGTERM, a failed step: the workers go now, not after their steps
            _stop_workers(pool)
            raise
        pool.shutdown(wait=True)
        return
    try:
        from distributed import Client
    except ImportError:
        raise ConfigError(f"[run] scheduler = {scheduler!r} needs dask.distributed: "
                          "pip install 'mitori[dask]'") from None
    try:
        client = Client(scheduler, timeout=f"{timeout_s}s")
    except (OSError, TimeoutError) as exc:
        raise ConfigError(f"[run] scheduler {scheduler!r} cannot be reached ({exc})") from None
    log.info("running steps on the Dask cluster at %s", scheduler)
    try:
        yield lambda fn: client.submit(fn, pure=False)
    finally:
        client.close()

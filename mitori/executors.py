"""Where independent steps run: in this process, in local worker processes, or on a Dask cluster.

Every step is a deterministic function of its input files, so the outputs are bit-identical whichever
executor runs them; only the wall-clock time differs.
"""

from __future__ import annotations

import contextlib
import logging
from concurrent.futures import ProcessPoolExecutor

from base.errors import ConfigError

log = logging.getLogger(__name__)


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
        with ProcessPoolExecutor(max_workers=workers) as pool:
            yield pool.submit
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

"""Several inputs at once: one keypoint file per video or image folder, in parallel processes, one progress bar.

Every input is checked before any work starts (it exists and opens; names are unique; the output folder is a
folder), so a typo fails in a second, not after an hour of detection. Each output is written atomically by its
own process; the results are the same bits whatever the number of processes (one thread per model each).
"""

from __future__ import annotations

import logging
import os
import queue
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import Manager
from pathlib import Path

from tqdm import tqdm

from base.errors import ConfigError
from capture.detect.config import DetectConfig
from capture.detect.run import detect_footage
from capture.footage.image_files import ImageFolder
from capture.footage.video import claimed_frame_count

log = logging.getLogger(__name__)


def output_paths(inputs: Sequence[str | os.PathLike], out_dir: str | os.PathLike) -> list[Path]:
    """``out_dir/<stem>.npz`` per input (``cam01.mp4`` -> ``cam01.npz``; a folder's own name).

    Raises:
        ConfigError: two inputs share a stem, or ``out_dir`` exists and is not a folder.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ConfigError("the output folder is a file, not a folder", out_dir)
    stems: dict[str, Path] = {}
    for path in map(Path, inputs):
        stem = path.name if path.is_dir() else path.stem
        if stem in stems:
            raise ConfigError(f"{stems[stem]} and {path} would both write {out_dir / (stem + '.npz')}; rename one "
                              "or detect them into different folders")
        stems[stem] = path
    return [out_dir / f"{stem}.npz" for stem in stems]


def probe(path: str | os.PathLike, conf: DetectConfig) -> int:
    """Check that ``path`` opens as footage, quickly (a video's first frame, a folder's first image); returns an
    estimate of the frames that will be detected (the container's count, within ``conf``'s range and step).

    Raises:
        FileNotFoundError, InputError: missing, empty, not a video, or a folder without images.
    """
    path = Path(path)
    if path.is_dir():
        count = ImageFolder(path).frame_count
    elif not path.exists():
        raise FileNotFoundError(f"{path}: video file or image folder not found")
    else:
        count = claimed_frame_count(path)
    stop = count if conf.stop is None else min(conf.stop, count)
    return len(range(conf.start, stop, conf.step))


class _Report:
    """A picklable progress callback: worker processes put frame counts on a manager queue."""

    def __init__(self, q):
        self.q = q

    def __call__(self, n: int) -> None:
        self.q.put(n)


def detect_all(inputs: Sequence[str | os.PathLike], out_dir: str | os.PathLike, conf: DetectConfig | None = None,
               jobs: int = 1, progress: bool = True) -> list[dict]:
    """Detect every input into ``out_dir/<stem>.npz`` (and ``.png`` contact sheets); summaries in input order.

    Args:
        inputs: video files and image folders.
        out_dir: created if missing.
        conf: the ``[detect]`` settings.
        jobs: worker processes (1: in this process).
        progress: show a progress bar over all frames (on a terminal).

    Raises:
        ConfigError: duplicate stems, an output folder that is a file.
        FileNotFoundError, InputError: an input that does not open (before any work), or fails while read.
    """
    conf = conf or DetectConfig()
    outputs = output_paths(inputs, out_dir)
    total = sum(probe(p, conf) for p in inputs)
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    with tqdm(total=total, desc="detecting", unit="frame", disable=None if progress else True) as bar:
        if jobs <= 1 or len(inputs) == 1:
            return [detect_footage(p, o, conf, progress=bar.update) for p, o in zip(inputs, outputs)]
        with Manager() as manager, ProcessPoolExecutor(max_workers=min(jobs, len(inputs))) as pool:
            q = manager.Queue()
            futures = [pool.submit(detect_footage, p, o, conf, progress=_Report(q)) for p, o in zip(inputs, outputs)]
            while not all(f.done() for f in futures):
                if any(f.done() and f.exception() is not None for f in futures):
                    for f in futures:
                        f.cancel()              # inputs not yet started; the running ones finish their file
                    break
                try:
                    bar.update(q.get(timeout=0.2))
                except queue.Empty:
                    pass
            while not q.empty():
                bar.update(q.get())
            return [f.result() for f in futures]

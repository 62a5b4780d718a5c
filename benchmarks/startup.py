"""Start-up time of the CLI: how long a command takes before (and besides) its work, against the interpreter's own.

    python benchmarks/startup.py [--repeats 7]

Each row runs a fresh ``python -m mitori ...`` (or ``python -c ...``) process ``--repeats`` times and prints the
median wall time, and its ratio to the bare interpreter (``python -c pass``) and to ``import numpy``, the floor
of any command that touches an array. ``teach info`` runs on teaching sets of 1, 10 and 100 motions (200 frames
each), made with ``mitori teach add`` from NPZ motion files, so the script measures whichever mitori the running
interpreter has installed (run it with another venv's python to compare two versions). Aims (issue 11):
``mitori --help`` <= 0.3 s, ``mitori teach info`` <= 0.8 s on the 2-core development machine.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

COCO17 = ("nose", "left_eye", "right_eye", "left_ear", "right_ear", "left_shoulder", "right_shoulder",
          "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_hip", "right_hip", "left_knee",
          "right_knee", "left_ankle", "right_ankle")


def _wall(args: list[str], repeats: int) -> float:
    """Median wall time of ``python *args``, seconds (one untimed warm-up run fills the OS file cache)."""
    times = []
    for k in range(repeats + 1):
        start = time.perf_counter()
        subprocess.run([sys.executable, *args], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        if k:
            times.append(time.perf_counter() - start)
    return statistics.median(times)


def _teaching_set(folder: Path, n_motions: int) -> Path:
    """A teaching set of ``n_motions`` random 200-frame motions, written through the CLI."""
    path = folder / f"set_{n_motions}.h5"
    rng = np.random.default_rng(n_motions)
    for m in range(n_motions):
        motion = folder / f"m{m}.npz"
        np.savez(motion, xyz=rng.normal(size=(200, 17, 3)), joint_names=np.array(COCO17), fps=np.float64(60.0),
                 name=np.array(f"motion_{m}"))
        subprocess.run([sys.executable, "-m", "mitori", "teach", "add", str(path), str(motion)], check=True,
                       stdout=subprocess.DEVNULL)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        sets = {n: _teaching_set(Path(tmp), n) for n in (1, 10, 100)}
        rows = [("python -c pass (the floor)", ["-c", "pass"]), ("python -c 'import numpy'", ["-c", "import numpy"]),
                ("mitori --help", ["-m", "mitori", "--help"]),
                ("mitori teach --help", ["-m", "mitori", "teach", "--help"]),
                ("python -c 'import mitori.config'", ["-c", "import mitori.config"])]
        rows += [(f"mitori teach info ({n} motions)", ["-m", "mitori", "teach", "info", str(p)])
                 for n, p in sets.items()]
        rows += [("python -c 'import capture, triangulate, teaching, match'",
                  ["-c", "import capture, triangulate, teaching, match"])]
        times = [(name, _wall(cmd, args.repeats)) for name, cmd in rows]
    floor, numpy_s = times[0][1], times[1][1]
    print(f"start-up, median of {args.repeats} runs ({sys.executable})")
    print(f"{'command':<58} {'seconds':>8} {'x python':>9} {'x numpy':>8}")
    for name, seconds in times:
        print(f"{name:<58} {seconds:>8.3f} {seconds / floor:>9.1f} {seconds / numpy_s:>8.1f}")


if __name__ == "__main__":
    main()

"""Teaching-set speed: write, load (the arrays matching needs) and dedup for 10, 100 and 1000 motions.

Each motion is 2000 frames of a 17-joint body. Also measures whether body axes should be stored or derived on
load: "load + derive axes" indexes the loaded joints, "load stored axes" reads an extra precomputed dataset.

    python benchmarks/teaching_set.py [--sizes 10 100 1000]

(Not ``benchmarks/teaching.py``: run as a script, a file of that name would shadow the ``teaching`` package
for every benchmark in this folder.)
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

from base.joints import COCO17, PARTS_8
from teaching import TeachingSet
from teaching.dedup import body_axes, remove_duplicates
from triangulate import Motion3D

FRAMES = 2000


def _motions(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    base = rng.normal(0, 0.3, (17, 3))
    for i in range(n):
        walk = np.cumsum(rng.normal(0, 0.004, (FRAMES, 17, 3)), axis=0)  # smooth-ish random motion
        yield Motion3D(base + walk, COCO17, 60.0, f"m{i:04d}")


def _timed(fn):
    start = time.perf_counter()
    out = fn()
    return time.perf_counter() - start, out


def bench(n: int, tmp: Path) -> dict:
    path = tmp / f"set_{n}.h5"
    motions = list(_motions(n))

    def write():
        with TeachingSet(path, "w") as ts:
            for m in motions:
                ts.add_motion(m)

    t_write, _ = _timed(write)

    def load():
        with TeachingSet(path) as ts:
            return ts.library()

    t_load, lib = _timed(load)
    t_axes, _ = _timed(lambda: body_axes(lib.xyz, lib.joint_names, PARTS_8))
    axes_path = tmp / f"axes_{n}.h5"
    with h5py.File(axes_path, "w") as h5:
        for i, m in enumerate(motions):
            h5.create_dataset(f"m{i}", data=body_axes(m.xyz, COCO17, PARTS_8), compression="gzip", shuffle=True)

    def load_axes():
        with h5py.File(axes_path, "r") as h5:
            return np.concatenate([h5[k][()] for k in h5])

    t_load_axes, _ = _timed(load_axes)
    t_dedup, kept = _timed(lambda: [len(remove_duplicates(m.xyz, COCO17, 0.01)) for m in motions])
    return {"motions": n, "frames": n * FRAMES, "size_mb": path.stat().st_size / 1e6, "write_s": t_write,
            "load_s": t_load, "derive_axes_s": t_axes, "stored_axes_s": t_load_axes, "dedup_s": t_dedup,
            "kept_pct": 100 * sum(kept) / (n * FRAMES)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10, 100, 1000])
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.sizes:
            rows.append(bench(n, Path(tmp)))
    print(f"{'motions':>8} {'frames':>9} {'file MB':>8} {'write s':>8} {'load s':>7} {'+derive axes s':>15} "
          f"{'stored axes s':>14} {'stored/derived':>15} {'dedup s':>8} {'kept %':>7}")
    for r in rows:
        print(f"{r['motions']:>8} {r['frames']:>9} {r['size_mb']:>8.1f} {r['write_s']:>8.2f} {r['load_s']:>7.2f} "
              f"{r['derive_axes_s']:>15.3f} {r['stored_axes_s']:>14.3f} "
              f"{r['stored_axes_s'] / max(r['derive_axes_s'], 1e-9):>14.1f}x {r['dedup_s']:>8.2f} "
              f"{r['kept_pct']:>7.1f}")


if __name__ == "__main__":
    main()

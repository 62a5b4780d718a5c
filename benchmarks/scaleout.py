"""Scale-out of a 20-trial session: in-process vs 2 local worker processes vs a 2-worker Dask LocalCluster.

Every trial is the demo's batting swing observed with its own noise seed, triangulated as its own step;
outputs are checked bit-identical across executors.

    python benchmarks/scaleout.py [--trials 20] [--set triangulate.KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import hashlib
import tempfile
import time
from pathlib import Path

from capture.keypoints.tracks2d import save_tracks_npz
from mitori.config import load_config
from mitori.pipeline import run_session
from mitori.synthetic import demo_scene, observe


def make_session(root: Path, n_trials: int) -> Path:
    scene = demo_scene(0)
    scene.rig.save(root / "calibration.toml")
    lines = ['[inputs]', 'calibration = "calibration.toml"', '']
    for k in range(n_trials):
        save_tracks_npz(observe(scene.rig, scene.motion, 1.0, 0.02, 0.01, seed=100 + k), root / f"trial_{k:02d}.npz")
        lines += ["[[inputs.trials]]", f'name = "trial_{k:02d}"', f'keypoints = "trial_{k:02d}.npz"', ""]
    (root / "session.toml").write_text("\n".join(lines))
    return root / "session.toml"


def timed_run(session: Path, out: Path, overrides: list[str]) -> tuple[float, str]:
    config = load_config(session, [f"run.out_dir={str(out)!r}", *overrides])
    start = time.perf_counter()
    run_session(config, session.parent)
    elapsed = time.perf_counter() - start
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in sorted((out / "motions").glob("*.npz"))))
    return elapsed, digest.hexdigest()[:12]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        session = make_session(Path(tmp), args.trials)
        for label, folder, workers in (("in-process (workers=1)", "a", 1), ("2 local worker processes", "b", 2)):
            rows.append((label,) + timed_run(session, Path(tmp) / folder, [f"run.workers={workers}", *args.overrides]))
        from distributed import LocalCluster

        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
            rows.append(("Dask LocalCluster, 2 workers",) + timed_run(
                session, Path(tmp) / "c", [f"run.scheduler={cluster.scheduler_address!r}", *args.overrides]))
    base = rows[0][1]
    print(f"{args.trials}-trial session (triangulate each trial, teach)")
    print(f"{'executor':<30} {'time s':>8} {'speed-up':>9}  outputs")
    for name, elapsed, digest in rows:
        print(f"{name:<30} {elapsed:>8.2f} {base / elapsed:>8.2f}x  {digest}")


if __name__ == "__main__":
    main()

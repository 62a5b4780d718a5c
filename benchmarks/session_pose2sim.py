"""End to end: ``mitori run`` of a session on the Pose2Sim demo, per-step times and the teaching set it makes.

    python benchmarks/session_pose2sim.py [--workers 2]

Fetches and caches the pose2sim wheels (``pose2sim_data.py``), copies the demo's 4 videos and Qualisys file into a
temporary session folder and runs ``configs/pose2sim_demo_session.toml`` on it (``--set inputs.folder=...``):
detect (BlazePose) -> tracks -> sync -> triangulate -> teach. Beside it, in the same run:

- the same recording from the OpenPose BODY_25B JSON that Pose2Sim ships (no detection; layout told apart by
  the data; the 0.4.15 wheel's own Qualisys file, cameras ``cam_01..04``);
- a synthetic session (the ``mitori demo`` scene's tracks and calibration, 6 cameras, two trials);
- rerunning unchanged, and rerunning a copy of the session folder elsewhere (stamps are relative: nothing runs).

Prints per-step wall-clock times (each step in its worker), the teaching set's summary (frames kept, joints,
bone-length SD of the 8 limb segments, mean reprojection error, sync offsets) and the reruns' cost.
"""

from __future__ import annotations

import argparse
import json
import logging
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import pose2sim_data as data

from mitori.config import load_config
from mitori.pipeline import run_session
from teaching import ops
from teaching.teaching_set import TeachingSet
from triangulate.holdout import bone_length_sd

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "pose2sim_demo_session.toml"
OPENPOSE_SESSION = """
[run]
figures = false
[inputs]
calibration = "calibration/Calib.qca.txt"
[[inputs.trials]]
name = "balancing"
fps = 60.0
sync = true
[inputs.trials.cameras]
""" + "\n".join(f'cam_0{k} = "pose/cam{k}_json"' for k in range(1, 5)) + "\n[triangulate]\nmax_reproj_error_px = 30.0\n"


def video_session(folder: Path) -> Path:
    """The demo's videos and calibration in ``folder`` (the layout the shipped config expects)."""
    src = data.single_person()
    for sub in ("videos", "calibration"):
        (folder / sub).mkdir(parents=True, exist_ok=True)
    for k in range(1, 5):
        shutil.copy(src / "videos" / f"cam0{k}.mp4", folder / "videos")
    shutil.copy(data.qualisys_file(), folder / "calibration")
    shutil.copy(CONFIG, folder / "session.toml")
    return folder / "session.toml"


def openpose_session(folder: Path) -> Path:
    demo = data.demo_0415()
    shutil.copytree(demo / "pose", folder / "pose")
    (folder / "calibration").mkdir(parents=True)
    shutil.copy(demo / "calibration" / "Calib.qca.txt", folder / "calibration")
    (folder / "session.toml").write_text(OPENPOSE_SESSION)
    return folder / "session.toml"


def synthetic_session(folder: Path) -> Path:
    from mitori.demo import write_inputs

    write_inputs(load_config(), folder, boards=False)
    (folder / "session.toml").write_text(
        '[run]\nfigures = false\n[inputs]\ncalibration = "truth/calibration.toml"\n'
        '[[inputs.trials]]\nname = "swing"\nkeypoints = "inputs/swing_tracks.npz"\n'
        '[[inputs.trials]]\nname = "squat"\nkeypoints = "inputs/squat_tracks.npz"\n')
    return folder / "session.toml"


def run(config_file: Path, workers: int, **overrides) -> tuple[list, float]:
    sets = [f"run.workers={workers}", f'run.out_dir="{config_file.parent / "out"}"',
            f'inputs.folder="{config_file.parent}"'] + [f"{k}={v}" for k, v in overrides.items()]
    config = load_config(config_file, sets)
    started = time.perf_counter()
    decisions = run_session(config, config_file.parent, source=config_file)
    return decisions, time.perf_counter() - started


def summary(out: Path) -> dict:
    row = {}
    with TeachingSet(out / "teaching.h5") as ts:
        for name in ts.motion_names:
            stored = ts.read_motion(name)
            m = stored.motion
            sd = bone_length_sd(m.xyz, m.joint_names)
            row[name] = dict(frames=f"{m.n_frames}/{stored.original_frames}", joints=len(m.joint_names), fps=m.fps,
                             bone_sd_mm=1000 * float(np.nanmedian(list(sd.values()))))
    for name in row:
        report = json.loads((out / "motions" / f"{name}.json").read_text())
        row[name]["reproj_px"] = report["mean_reproj_error_px"]
        row[name]["reconstructed"] = report["reconstructed_fraction"]
        offsets = out / "sync" / f"{name}.json"
        if offsets.is_file():
            doc = json.loads(offsets.read_text())
            row[name]["offsets"] = " ".join(f"{c['offset_frames']:+.2f}{'?' if c['ambiguous'] else ''}"
                                            for c in doc["cameras"])
    row["_problems"] = len(ops.validate(out / "teaching.h5"))
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    logging.basicConfig(level=logging.ERROR, format="%(levelname)s %(name)s: %(message)s")
    labels = {"videos": video_session, "openpose": openpose_session, "synthetic": synthetic_session}
    with tempfile.TemporaryDirectory() as tmp:
        results = {}
        for label, make in labels.items():
            config = make(Path(tmp) / label)
            first, total = run(config, args.workers)
            again, again_s = run(config, args.workers)
            copy = Path(tmp) / "copies" / label
            shutil.copytree(config.parent, copy)
            copied, copied_s = run(copy / "session.toml", args.workers)
            results[label] = dict(steps={d.step.name: d.seconds for d in first}, total=total,
                                  again=(sum(d.run for d in again), len(again), again_s),
                                  copied=(sum(d.run for d in copied), len(copied), copied_s),
                                  summary=summary(config.parent / "out"))
    print_tables(results)


def print_tables(results: dict) -> None:
    labels = list(results)
    print(f"\n## Per-step wall-clock time (s), {', '.join(labels)} sessions\n")
    print("| step | " + " | ".join(labels) + " |\n|---|" + "---:|" * len(labels))
    kinds = []
    for label in labels:
        for name in results[label]["steps"]:
            kind = name.split(":")[0] + (":" + name.split("/")[-1] if name.startswith("detect:") else "")
            if kind not in kinds:
                kinds.append(kind)
    for kind in kinds:
        cells = []
        for label in labels:
            times = [s for n, s in results[label]["steps"].items()
                     if (n.split(":")[0] + (":" + n.split("/")[-1] if n.startswith("detect:") else "")) == kind]
            cells.append(f"{sum(times):.2f}" if times else "-")
        print(f"| {kind} | " + " | ".join(cells) + " |")
    print("| **whole run** | " + " | ".join(f"**{results[lb]['total']:.1f}**" for lb in labels) + " |")
    print("\n## Reruns: steps run / steps, seconds (ratio to the first run)\n")
    print("| session | first run (s) | unchanged rerun | copied folder, rerun |\n|---|---:|---:|---:|")
    for label in labels:
        r = results[label]
        cells = [f"{n}/{m}, {s:.2f} s ({s / r['total']:.3f})" for n, m, s in (r["again"], r["copied"])]
        print(f"| {label} | {r['total']:.1f} | " + " | ".join(cells) + " |")
    print("\n## The teaching sets\n")
    print("| session | motion | frames kept | joints | fps | reconstructed | mean reproj (px) | limb bone SD (mm, "
          "median of 8) | sync offsets (frames; ? ambiguous) | validate problems |\n|---|---|---:|---:|---:|---:|---:|"
          "---:|---|---:|")
    for label in labels:
        rows = results[label]["summary"]
        for name, row in rows.items():
            if name.startswith("_"):
                continue
            print(f"| {label} | {name} | {row['frames']} | {row['joints']} | {row['fps']:g} | "
                  f"{100 * row['reconstructed']:.1f}% | {row['reproj_px']:.1f} | {row['bone_sd_mm']:.1f} | "
                  f"{row.get('offsets', '-')} | {rows['_problems']} |")


if __name__ == "__main__":
    main()

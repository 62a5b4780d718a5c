"""``mitori run`` with ``[refine]`` off and on: what the run's refine step does to its outputs, on real sessions.

    python benchmarks/real_refine_run.py

Sessions (the session folders are cached under ``BENCH_CACHE/refine_run/``, so detection runs once):

- the Pose2Sim demo's 4 videos (``configs/pose2sim_demo_session.toml``: BlazePose, sync, the Qualisys file);
- the same recording from the OpenPose BODY_25B JSON Pose2Sim ships (``session_pose2sim.openpose_session``);
- the synthetic ``mitori demo`` scene (6 cameras, two trials), its calibration with cam_1 knocked by 3 deg / 5 cm.

Each is run with refine off (the baseline), then on with ``frames = "0:50"`` (schur and pycolmap), then on every
frame. Per run: the triangulate step's mean reprojection error and the mean over the 8 limb segments of the
bone-length SD (from ``motions/<trial>.json`` / ``.npz``), the leave-one-camera-out error of the plain DLT on
frames 50-99 with the rig the run triangulated with (``triangulate/holdout.py``; frames 0-49 are where
``0:50`` refined, so that row is honest, the every-frame row in-sample), the refine step's wall time (its stamp)
and, on the synthetic scene, the worst camera's distance from the true rig.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
from pathlib import Path

import numpy as np
import pose2sim_data as data
from session_pose2sim import openpose_session, video_session

from capture.cameras.group import CameraGroup
from capture.keypoints import read_tracks
from mitori.config import load_config
from mitori.pipeline import run_session
from triangulate.holdout import bone_length_sd, leave_one_camera_out, plain_dlt
from triangulate.motion import load_motion_npz
from triangulate.offsets import apply_offsets, load_offsets
from triangulate.selfcal import knocked_rig, rig_difference

RUNS = (("off", []),
        ("on, frames 0:50", ["refine.enabled=true", "refine.frames=0:50"]),
        ("on, frames 0:50, pycolmap", ["refine.enabled=true", "refine.frames=0:50", "refine.solver=pycolmap"]),
        ("on, all frames (max_frames 300; in-sample)", ["refine.enabled=true"]))
SYNTHETIC = """[run]
figures = false
[inputs]
calibration = "knocked.toml"
[[inputs.trials]]
name = "swing"
keypoints = "inputs/swing_tracks.npz"
[[inputs.trials]]
name = "squat"
keypoints = "inputs/squat_tracks.npz"
"""


def synthetic_session(folder: Path) -> Path:
    from mitori.demo import write_inputs

    write_inputs(load_config(), folder, boards=False)
    rig = CameraGroup.load(folder / "truth/calibration.toml")
    knocked_rig(rig, (1,), 3.0, 0.05, seed=0).save(folder / "knocked.toml")
    (folder / "session.toml").write_text(SYNTHETIC)
    return folder / "session.toml"


def session(name: str, make) -> Path:
    folder = data.BENCH_CACHE / "refine_run" / name
    if not (folder / "session.toml").is_file():
        folder.mkdir(parents=True, exist_ok=True)
        make(folder)
    return folder / "session.toml"


def measure(cfg: Path, overrides: list[str], trial: str, truth: CameraGroup | None) -> dict:
    config = load_config(cfg, overrides + ["run.out_dir=out", "run.workers=2"])
    decisions = run_session(config, cfg.parent, source=cfg)
    out = cfg.parent / "out"
    refine = next((d for d in decisions if d.step.stage == "refine"), None)
    rig_file = out / "refine/calibration.toml" if refine else cfg.parent / config.inputs.calibration
    rig = CameraGroup.load(rig_file)
    quality = json.loads((out / "motions" / f"{trial}.json").read_text())
    motion = load_motion_npz(out / "motions" / f"{trial}.npz")
    tracks_file = out / "tracks" / f"{trial}.npz"
    if not tracks_file.is_file():
        tracks_file = cfg.parent / next(t.keypoints for t in config.inputs.trials if t.name == trial)
    tracks = read_tracks(tracks_file, cameras=CameraGroup.load(cfg.parent / config.inputs.calibration))
    offsets = out / "sync" / f"{trial}.json"
    if offsets.is_file():
        tracks = apply_offsets(tracks, load_offsets(offsets))
    row = {"reproj": quality["mean_reproj_error_px"],
           "bone_sd_mm": 1000 * float(np.nanmean(list(bone_length_sd(motion.xyz, motion.joint_names).values()))),
           "held_out": leave_one_camera_out(rig, tracks, plain_dlt(), frames=(50, 100)).mean_px,
           "refine_s": json.loads((out / ".stamps/refine.json").read_text())["seconds"] if refine else None}
    if truth is not None:
        rot, moved, scale = rig_difference(truth, rig)
        row["truth"] = f"{rot.max():.3f} deg / {moved.max():.1f} mm / {100 * abs(scale - 1):.2f} %"
    return row


def main() -> None:
    logging.basicConfig(level=logging.ERROR)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    sessions = [("Pose2Sim videos (BlazePose)", session("videos", video_session), "balancing", None),
                ("Pose2Sim OpenPose JSON", session("openpose", openpose_session), "balancing", None)]
    synthetic = session("synthetic", synthetic_session)
    sessions.append(("synthetic, cam_1 knocked", synthetic, "squat",
                     CameraGroup.load(synthetic.parent / "truth/calibration.toml")))
    print("| session | refine | mean reproj px | limb bone SD mm | held-out px (50-99) | x off | refine wall s | "
          "worst camera vs truth |")
    print("|---|---|---|---|---|---|---|---|")
    for label, cfg, trial, truth in sessions:
        base = None
        for name, overrides in RUNS:
            row = measure(cfg, overrides, trial, truth)
            base = base or row["held_out"]
            secs = f"{row['refine_s']:.1f}" if row["refine_s"] is not None else "-"
            print(f"| {label} | {name} | {row['reproj']:.2f} | {row['bone_sd_mm']:.1f} | {row['held_out']:.2f} | "
                  f"{row['held_out'] / base:.2f} | {secs} | {row.get('truth', '-')} |", flush=True)
    shutil.rmtree(data.BENCH_CACHE / "refine_run" / "synthetic" / "out", ignore_errors=True)


if __name__ == "__main__":
    main()

"""``mitori demo``: the whole pipeline on the built-in synthetic capture, scored against its ground truth.

The scene (a batting swing filmed by a 6-camera ring, and a second motion) is written to ``OUT/inputs`` as the
files a lab would have: a calibration TOML, 2D track files, and a broadcast annotation file with 8 clicks of a
differently proportioned batter. Then each stage runs on those files, exactly as on real data.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

import numpy as np

from capture.fileio import write_text_atomic
from capture.skeleton import PARTS_4
from capture.tracks import save_tracks_npz
from match.annotations import AnnotatedFrame, Annotations, save_annotations
from match.metrics import pa_mpjpe
from match.result import Clicks
from mitori.config import RunConfig
from mitori.pipeline import describe, run_session
from mitori.session_config import InputsConfig, Trial
from mitori.synthetic import click, demo_scene, observe
from teaching import TeachingSet
from triangulate.motion import load_motion_npz

log = logging.getLogger(__name__)

CLICKED_JOINTS = tuple(dict.fromkeys(j for p in PARTS_4 for j in (p.proximal, p.distal)))  # the paper's 8


def write_inputs(config: RunConfig, inputs: Path):
    """Generate the scene and write the lab's input files; returns (scene, {motion name: tracks path}, clicks path)."""
    conf = config.demo
    scene = demo_scene(conf.seed)
    scene.rig.save(inputs / "calibration.toml", {"source": "mitori demo (true synthetic cameras)"})
    tracks = {}
    for k, motion in enumerate((scene.motion, scene.second_motion)):
        observed = observe(scene.rig, motion, noise_px=conf.noise_px, dropout=conf.dropout,
                           outlier_rate=conf.outlier_rate, seed=conf.seed + 1 + k)
        tracks[motion.name] = inputs / f"{motion.name}_tracks.npz"
        save_tracks_npz(observed, tracks[motion.name])
    camera = scene.broadcast
    pose = scene.query_motion.xyz[scene.query_frame]
    points = click(camera, pose, scene.query_motion.joint_names, CLICKED_JOINTS, conf.click_noise_px, conf.seed)
    clicks = Clicks.from_dict(points, camera.image_wh[0], frame=scene.query_frame)
    annotations = Annotations(tuple(camera.image_wh[0]), scene.query_motion.fps, (AnnotatedFrame(clicks, "demo"),))
    save_annotations(annotations, inputs / "broadcast_clicks.json")
    return scene, tracks, inputs / "broadcast_clicks.json"


def session_config(config: RunConfig, out: Path, tracks: dict[str, Path], clicks: Path) -> RunConfig:
    """``config`` with ``[inputs]`` naming the demo's generated files and ``[run] out_dir = out``."""
    inputs = InputsConfig(calibration=str(out / "inputs" / "calibration.toml"), annotations=[str(clicks)],
                          trials=[Trial(name=name, keypoints=str(path)) for name, path in tracks.items()])
    return config.model_copy(update={"inputs": inputs, "run": config.run.model_copy(update={"out_dir": str(out)})})


def run_demo(out: Path, config: RunConfig) -> dict:
    """Generate the scene's input files into ``out/inputs``, run the session on them through the same runner as
    ``mitori run``, and score it; returns (and writes ``out/summary.json``) the numbers.

    A second run into the same ``out`` regenerates bit-identical inputs, so every step is skipped.
    """
    start = time.perf_counter()
    out = Path(out).resolve()
    scene, tracks, clicks_path = write_inputs(config, out / "inputs")
    decisions = run_session(session_config(config, out, tracks, clicks_path), out)
    log.info("demo steps:\n%s", describe(decisions))
    with TeachingSet(out / "teaching.h5") as ts:
        kept = {name: ts.read_motion(name).motion.n_frames for name in ts.motion_names}
    result = json.loads((out / "match" / f"{clicks_path.stem}.json").read_text())["results"][0]
    summary = score(scene, out / "motions" / f"{scene.motion.name}.npz", kept, result)
    summary["steps_run"] = sum(d.run for d in decisions)
    summary["elapsed_s"] = round(time.perf_counter() - start, 3)
    write_text_atomic(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    return summary


def score(scene, swing_path: Path, kept: dict[str, int], result: dict) -> dict:
    """The demo's numbers, each measured against the scene's ground truth."""
    swing = load_motion_npz(swing_path)
    err = np.linalg.norm(swing.xyz - scene.motion.xyz, axis=-1)
    truth = scene.query_motion.xyz[scene.query_frame]
    ok = bool(result["ok"])
    frame_error = abs(result["frame"] - scene.query_frame) if ok and result["motion"] == scene.motion.name else None
    return {
        "triangulation": {"mean_error_mm": round(float(np.nanmean(err)) * 1000, 3),
                          "p95_error_mm": round(float(np.nanpercentile(err, 95)) * 1000, 3),
                          "reconstructed_fraction": round(float(np.isfinite(err).mean()), 4)},
        "teaching": {"motions": len(kept), "frames": int(sum(kept.values())),
                     "original_frames": scene.motion.n_frames + scene.second_motion.n_frames},
        "match": {"ok": ok, "reason": result["reason"], "chosen_motion": result["motion"],
                  "chosen_frame": result["frame"], "true_motion": scene.motion.name, "true_frame": scene.query_frame,
                  "frame_error": frame_error,
                  "pa_mpjpe_mm": round(pa_mpjpe(np.array(result["joints3d"], float), truth) * 1000, 2) if ok else None},
    }


def summary_table(summary: dict) -> str:
    """A short human-readable table of the demo's numbers."""
    t, te, m = summary["triangulation"], summary["teaching"], summary["match"]
    rows = [
        ("triangulation", f"mean 3D error {t['mean_error_mm']:.1f} mm (p95 {t['p95_error_mm']:.1f} mm), "
                          f"{100 * t['reconstructed_fraction']:.1f}% of joints reconstructed"),
        ("teaching set", f"{te['motions']} motions, {te['frames']} frames kept of {te['original_frames']}"),
        ("match", f"chose {m['chosen_motion']} frame {m['chosen_frame']} (true: {m['true_motion']} frame "
                  f"{m['true_frame']}, error {m['frame_error']} frames), PA-MPJPE {m['pa_mpjpe_mm']} mm"
         if m["ok"] else f"failed: {m['reason']}"),
        ("elapsed", f"{summary['elapsed_s']:.1f} s"),
    ]
    width = max(len(r[0]) for r in rows)
    return "\n".join(f"{name:<{width}}  {text}" for name, text in rows)

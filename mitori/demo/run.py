"""``mitori demo``: the whole pipeline on the built-in synthetic capture, scored against its ground truth.

The scene (a batting swing filmed by a 6-camera ring, and a second motion) is written to ``OUT/inputs`` as the
files a lab would have: ChArUco board images per camera (rendered with the lenses' distortion, blur and noise),
2D track files, and a broadcast annotation file with 8 clicks of a differently proportioned batter. Then the
session runs on those files through the same runner as ``mitori run``, exactly as on real data: calibrate,
triangulate, teach, match. ``OUT/truth/calibration.toml`` holds the true cameras, for comparison only.
"""

from __future__ import annotations

import hashlib
import json
import logging
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from base.files import atomic_path, write_text_atomic
from base.joints import PARTS_4
from base.poses import rotation_angle_deg
from capture.cameras.group import CameraGroup
from capture.keypoints.tracks2d import save_tracks_npz
from match.annotations import AnnotatedFrame, Annotations, save_annotations
from match.metrics import pa_mpjpe
from match.result import Clicks
from match.run import match_annotations, with_preset
from mitori.config import RunConfig
from mitori.pipeline import describe, run_session
from mitori.session_config import InputsConfig, Trial
from mitori.synthetic import click, demo_scene, observe
from teaching import TeachingSet
from triangulate.motion import load_motion_npz

log = logging.getLogger(__name__)

CLICKED_JOINTS = tuple(dict.fromkeys(j for p in PARTS_4 for j in (p.proximal, p.distal)))  # the paper's 8
#: The broadcast clip: frames around the query frame (mid-swing, where poses change fastest), 2 apart.
CLIP_OFFSETS = np.array([-4, -2, 0, 2, 4])


#: The demo's board: large enough for the 4.5 m ring to see it lying on the floor (view 0, the world frame).
#: A board moved through a capture volume covers ~21 % of each image, so the coverage warning is set below that.
DEMO_BOARD = {"board": "charuco", "squares_x": 10, "squares_y": 7, "square_m": 0.15, "marker_m": 0.1125,
              "dictionary": "DICT_4X4_50", "floor_view": 0, "min_coverage": 0.15}


#: The modules whose code decides the board images' bytes: a change to any of them renders the views anew.
_RENDERER_MODULES = ("mitori.synthetic.board_views", "mitori.synthetic.camera_rigs", "mitori.demo.run")


def _board_images_key(scene, board_conf, config: RunConfig) -> str:
    """What the rendered board views depend on: the cameras, the board, the demo settings, the renderer's code
    and the libraries that draw and seed it."""
    import importlib

    import cv2

    h = hashlib.blake2b(digest_size=16)
    h.update(json.dumps({"demo": config.demo.model_dump(mode="json"), "board": board_conf.model_dump(mode="json"),
                         "versions": [cv2.__version__, np.__version__],
                         "K": scene.rig.K.tolist(), "R": scene.rig.R.tolist(), "t": scene.rig.t.tolist(),
                         "dist": scene.rig.dist.tolist(), "image_wh": scene.rig.image_wh.tolist()},
                        sort_keys=True).encode())
    for name in _RENDERER_MODULES:
        h.update(Path(importlib.import_module(name).__file__).read_bytes())
    return h.hexdigest()


def _file_hash(path: Path) -> str:
    with open(path, "rb") as fh:
        return hashlib.file_digest(fh, "blake2b").hexdigest()


def _board_images_current(folder: Path, key: str) -> dict[str, list[str]] | None:
    """The camera folders if ``folder/manifest.json`` was written for ``key`` and every view it lists is there
    with its recorded bytes (hash); else None."""
    try:
        manifest = json.loads((folder / "manifest.json").read_text())
        if manifest.get("key") != key:
            return None
        for rel, digest in manifest["files"].items():
            if _file_hash(folder / rel) != digest:
                return None
        return {name: [str(folder / name)] for name in manifest["cameras"]}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None


def encode_view(image: np.ndarray) -> bytes:
    """A rendered view as PNG bytes: lossless and quick, the sub filter with run-length coding writes a noisy
    1920x1080 view in ~9 ms (223 KB) where the default filters took ~25 ms (253 KB); the demo writes 360."""
    import cv2

    ok, png = cv2.imencode(".png", image, [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_FILTER,
                                           cv2.IMWRITE_PNG_FILTER_SUB, cv2.IMWRITE_PNG_STRATEGY,
                                           cv2.IMWRITE_PNG_STRATEGY_RLE])
    if not ok:
        raise RuntimeError("OpenCV could not encode a board view as PNG")
    return png.tobytes()


def write_board_images(scene, config: RunConfig, folder: Path) -> dict[str, list[str]]:
    """Render the demo board's synchronised views for every rig camera as PNG files; camera -> its folder.

    ``folder/manifest.json`` records what the views were rendered from and each file's hash: a rerun whose
    views are all present and unchanged skips rendering (they would come out bit for bit the same; rendering
    and encoding 360 views is most of a rerun's time).
    """
    from capture.calibration.run import board_from_config
    from mitori.synthetic.board_views import render_charuco_views

    board_conf = config.calibrate.model_copy(update=DEMO_BOARD)
    key = _board_images_key(scene, board_conf, config)
    current = _board_images_current(folder, key)
    if current is not None:
        log.info("board images in %s are up to date (their manifest's hashes match): not rendered again", folder)
        return current
    board = board_from_config(board_conf)
    views = render_charuco_views(scene.rig, board, config.demo.board_views, seed=config.demo.seed, blur=0.8,
                                 noise=2.0, floor_view=True)
    (folder / "manifest.json").unlink(missing_ok=True)   # no manifest while views are half rewritten
    files = {}
    for name, images in tqdm(views.images.items(), desc="rendering board views", unit="camera", disable=None,
                             leave=False):
        for v in range(len(images)):
            rel = f"{name}/view_{v:03d}.png"
            data = encode_view(images[v])
            with atomic_path(folder / rel) as tmp:
                tmp.write_bytes(data)
            files[rel] = hashlib.blake2b(data).hexdigest()
    write_text_atomic(folder / "manifest.json", json.dumps({"key": key, "cameras": list(views.images),
                                                            "files": files}, indent=1) + "\n")
    return {name: [str(folder / name)] for name in views.images}


def write_inputs(config: RunConfig, root: Path, boards: bool = True):
    """Generate the scene; write the lab's input files into ``root/inputs`` and the true cameras into
    ``root/truth/calibration.toml``. Returns (scene, {motion: tracks path}, clicks path, {camera: board folder}).
    """
    conf = config.demo
    scene = demo_scene(conf.seed)
    inputs = root / "inputs"
    scene.rig.save(root / "truth" / "calibration.toml", {"source": "mitori demo (true synthetic cameras)"})
    board_folders = write_board_images(scene, config, inputs / "boards") if boards else {}
    tracks = {}
    for k, motion in enumerate((scene.motion, scene.second_motion)):
        observed = observe(scene.rig, motion, noise_px=conf.noise_px, dropout=conf.dropout,
                           outlier_rate=conf.outlier_rate, seed=conf.seed + 1 + k)
        tracks[motion.name] = inputs / f"{motion.name}_tracks.npz"
        save_tracks_npz(observed, tracks[motion.name])
    camera, frames = scene.broadcast, []
    for k, frame in enumerate(CLIP_OFFSETS + scene.query_frame):
        pose = scene.query_motion.xyz[frame]
        points = click(camera, pose, scene.query_motion.joint_names, CLICKED_JOINTS, conf.click_noise_px,
                       conf.seed + k)
        frames.append(AnnotatedFrame(Clicks.from_dict(points, camera.image_wh[0], frame=int(frame)), "demo"))
    annotations = Annotations(tuple(camera.image_wh[0]), scene.query_motion.fps, tuple(frames))
    save_annotations(annotations, inputs / "broadcast_clicks.json")
    return scene, tracks, inputs / "broadcast_clicks.json", board_folders


def session_config(config: RunConfig, out: Path, tracks: dict[str, Path], clicks: Path,
                   boards: dict[str, list[str]]) -> RunConfig:
    """``config`` with ``[inputs]`` naming the demo's generated files, the demo board in ``[calibrate]``, and
    ``[run] out_dir = out``."""
    inputs = InputsConfig(boards=boards, annotations=[str(clicks)],
                          trials=[Trial(name=name, keypoints=str(path)) for name, path in tracks.items()])
    return config.model_copy(update={"inputs": inputs, "calibrate": config.calibrate.model_copy(update=DEMO_BOARD),
                                     "run": config.run.model_copy(update={"out_dir": str(out)})})


def run_demo(out: Path, config: RunConfig) -> dict:
    """Generate the scene's input files into ``out/inputs``, run the session on them through the same runner as
    ``mitori run``, and score it; returns (and writes ``out/summary.json``) the numbers.

    A second run into the same ``out`` regenerates bit-identical inputs, so every step is skipped.
    """
    start = time.perf_counter()
    out = Path(out).resolve()
    scene, tracks, clicks_path, boards = write_inputs(config, out)
    decisions = run_session(session_config(config, out, tracks, clicks_path, boards), out)
    log.info("demo steps:\n%s", describe(decisions))
    with TeachingSet(out / "teaching.h5") as ts:
        kept = {name: ts.read_motion(name).motion.n_frames for name in ts.motion_names}
    entries = json.loads((out / "match" / f"{clicks_path.stem}.json").read_text())["frames"]
    papers = [r.to_entry(curves=False)
              for r in match_annotations(with_preset(config.match, "paper"), out / "teaching.h5", clicks_path)]
    frames = [e["query_frame"] for e in entries]
    middle = frames.index(scene.query_frame)
    summary = score(scene, out / "motions" / f"{scene.motion.name}.npz", kept)
    summary["calibration"] = calibration_score(scene, out)
    summary["match"] = match_score(scene, entries[middle])
    summary["match_paper"] = match_score(scene, papers[middle])
    summary["clip"] = {"frames": frames,
                       "frame_errors": [match_score(scene, e, e["query_frame"])["frame_error"] for e in entries],
                       "paper_frame_errors": [match_score(scene, e, e["query_frame"])["frame_error"]
                                              for e in papers]}
    summary["steps_run"] = sum(d.run for d in decisions)
    summary["elapsed_s"] = round(time.perf_counter() - start, 3)
    write_text_atomic(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    return summary


def match_score(scene, entry: dict, true_frame: int | None = None) -> dict:
    """One results-file entry scored against its true frame (default: the query frame) and true 3D pose."""
    true_frame = scene.query_frame if true_frame is None else true_frame
    ok, truth = bool(entry["ok"]), scene.query_motion.xyz[true_frame]
    right = ok and entry["motion"] == scene.motion.name
    pose = np.array([entry["joints3d"][n] for n in scene.query_motion.joint_names], float) if ok else None
    turn = None
    if ok:
        R, R_true = np.array(entry["camera"]["R"], float), np.asarray(scene.broadcast.cam_from_world)[0, :, :3]
        turn = round(float(rotation_angle_deg(R, R_true)), 1)
    return {"ok": ok, "reason": entry["reason"], "chosen_motion": entry["motion"],
            "chosen_frame": entry["teaching_frame"], "true_motion": scene.motion.name,
            "true_frame": true_frame,
            "frame_error": abs(entry["teaching_frame"] - true_frame) if right else None,
            "pa_mpjpe_mm": round(pa_mpjpe(pose, truth) * 1000, 2) if ok else None, "camera_error_deg": turn}


def score(scene, swing_path: Path, kept: dict[str, int]) -> dict:
    """Triangulation and teaching-set numbers, measured against the scene's ground truth."""
    swing = load_motion_npz(swing_path)
    err = np.linalg.norm(swing.xyz - scene.motion.xyz, axis=-1)
    return {
        "triangulation": {"mean_error_mm": round(float(np.nanmean(err)) * 1000, 3),
                          "p95_error_mm": round(float(np.nanpercentile(err, 95)) * 1000, 3),
                          "reconstructed_fraction": round(float(np.isfinite(err).mean()), 4)},
        "teaching": {"motions": len(kept), "frames": int(sum(kept.values())),
                     "original_frames": scene.motion.n_frames + scene.second_motion.n_frames},
    }


def calibration_score(scene, out: Path) -> dict:
    """The calibrated rig against the true one: worst-camera focal, rotation and centre errors, and RMS."""
    from capture.calibration.camera_errors import compare_cameras

    rms = json.loads((out / "calibration_report" / "report.json").read_text())["rms_px"]
    numbers = compare_cameras(CameraGroup.load(out / "calibration.toml"), scene.rig, rms)
    return {k: round(float(v), 4) for k, v in numbers.items()}


def summary_table(summary: dict) -> str:
    """A short human-readable table of the demo's numbers."""
    t, te, c = summary["triangulation"], summary["teaching"], summary["calibration"]

    def match_row(m: dict) -> str:
        if not m["ok"]:
            return f"failed: {m['reason']}"
        error = f"error {m['frame_error']} frames" if m["frame_error"] is not None else "wrong motion"
        return (f"chose {m['chosen_motion']} frame {m['chosen_frame']} (true: {m['true_motion']} frame "
                f"{m['true_frame']}, {error}), PA-MPJPE {m['pa_mpjpe_mm']} mm, "
                f"camera {m['camera_error_deg']} deg off")

    rows = [
        ("calibration", f"reprojection RMS {c['rms_px']:.2f} px; worst camera: focal {c['focal_error_pct']:.3f} %, "
                        f"rotation {c['rotation_error_deg']:.3f} deg, centre {c['center_error_mm']:.1f} mm"),
        ("triangulation", f"mean 3D error {t['mean_error_mm']:.1f} mm (p95 {t['p95_error_mm']:.1f} mm), "
                          f"{100 * t['reconstructed_fraction']:.1f}% of joints reconstructed"),
        ("teaching set", f"{te['motions']} motions, {te['frames']} frames kept of {te['original_frames']}"),
        ("match", match_row(summary["match"])),
        ("match (paper)", match_row(summary["match_paper"]) + "  [4 parts, line residual, 3-tap]"),
        ("clip", f"frames {summary['clip']['frames']}: frame errors {summary['clip']['frame_errors']} "
                 f"(paper: {summary['clip']['paper_frame_errors']}; None = wrong motion)"),
        ("elapsed", f"{summary['elapsed_s']:.1f} s"),
    ]
    width = max(len(r[0]) for r in rows)
    return "\n".join(f"{name:<{width}}  {text}" for name, text in rows)

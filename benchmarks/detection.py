"""2D detection on the real Pose2Sim demo: detection rate, confidence, speed, left/right fixes, accuracy.

    python benchmarks/detection.py [--jobs 2] [--skip-baselines]

Data: the 4 synchronised 60 fps videos of ``pose2sim`` 0.10.49's ``Demo_SinglePerson`` (100 frames each; cam01
and cam02 1080x1920, cam02 VP9; cam03 and cam04 1088x1920), and from ``pose2sim`` 0.4.15 the OpenPose BODY_25B
JSON of the same videos and Pose2Sim's conversion of the lab's Qualisys calibration (1088x1920). Both wheels are
fetched with ``pip download`` into ``$MITORI_CACHE/realdata`` (default ``~/.cache/mitori/realdata``) if missing.
The detections are written to ``$MITORI_CACHE/bench/blazepose/camXX.npz`` (+ contact sheets) for other
benchmarks to compare.

Tables:
1. per camera: frames, frames with the person, mean joint confidence (joints >= 0.3), frames/s of that input's
   process, frames whose left/right was swapped back.
2. speed over the 4 videos (total frames / wall time), side by side: tracking in 2 processes (mitori's
   default), tracking in 1 process, and the detector on every frame (MediaPipe's static-image mode) in 2.
3. leave-one-camera-out error: the 12 limb joints triangulated from 3 cameras (observations with score >= 0.3),
   projected into the 4th, median pixel distance to that camera's own detections (score >= 0.3); mean over
   the 4 choices. For these detections, for them without the left/right correction, and for the shipped
   OpenPose JSON; plain unweighted DLT (the baseline) and confidence-weighted DLT (both without the robust gate
   or Gauss-Newton steps). Floors: detection >= 98 % of frames per camera, >= 15 frames/s, and the BlazePose
   error no worse than OpenPose's.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
import zipfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from base.joints import LIMB_JOINTS
from capture.cameras.group import CameraGroup
from capture.detect.batch import detect_all
from capture.detect.config import DetectConfig
from capture.detect.run import detect_footage
from capture.footage import match_calibration_size
from capture.keypoints import read_tracks
from triangulate.config import PLAIN_DLT
from triangulate.people import choose_people
from triangulate.points import triangulate

CAMERAS = ("cam01", "cam02", "cam03", "cam04")
MIN_SCORE = 0.3


def cache_dir() -> Path:
    return Path(os.environ.get("MITORI_CACHE", Path.home() / ".cache" / "mitori"))


def pose2sim(version: str) -> Path:
    """The unzipped ``pose2sim`` wheel of ``version`` (downloaded with pip into the cache if missing)."""
    root = cache_dir() / "realdata"
    folder = root / f"pose2sim-{version}-py3-none-any"
    if not folder.is_dir():
        root.mkdir(parents=True, exist_ok=True)
        subprocess.run([sys.executable, "-m", "pip", "download", "--no-deps", "-q", "-d", str(root),
                        f"pose2sim=={version}"], check=True)
        with zipfile.ZipFile(root / f"pose2sim-{version}-py3-none-any.whl") as zf:
            zf.extractall(folder)
    return folder / "Pose2Sim"


class Untracked:
    """BlazePose with its detector on every frame (MediaPipe's static-image mode): the speed baseline."""

    def __init__(self, inner):
        self.inner, self.name, self.joint_names = inner, inner.name + "_static", inner.joint_names

    def detect(self, image, tracked, wanted, time_s):
        return self.inner.detect(image, None, wanted, time_s)


def _static(video: Path, out: Path) -> dict:
    from capture.detect.blazepose import BlazePose

    return detect_footage(video, out, DetectConfig(contact_sheet=False), backend=Untracked(BlazePose()))


def speed_rows(videos, out: Path, jobs: int, baselines: bool):
    """(label, wall seconds, summaries) per way of running; the first is mitori's default."""
    rows = []
    start = time.perf_counter()
    summaries = detect_all(videos, out, DetectConfig(), jobs=jobs, progress=False)
    rows.append((f"tracking, {jobs} processes (default)", time.perf_counter() - start, summaries))
    if baselines:
        scratch = out / "baselines"
        start = time.perf_counter()
        detect_all(videos, scratch, DetectConfig(contact_sheet=False), jobs=1, progress=False)
        rows.append(("tracking, 1 process", time.perf_counter() - start, None))
        start = time.perf_counter()
        with ProcessPoolExecutor(jobs) as pool:
            list(pool.map(_static, videos, [scratch / f"{v.stem}_static.npz" for v in videos]))
        rows.append((f"detector on every frame, {jobs} processes", time.perf_counter() - start, None))
    return rows


def leave_one_out(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray, weighted: bool) -> list[float]:
    """Per held-out camera: median pixel distance between the 3-camera triangulation's projection and its own
    detections (score >= 0.3). ``xy (C, F, J, 2)``, ``score (C, F, J)``."""
    good = score >= MIN_SCORE
    xy = np.where(good[..., None], xy, np.nan)
    out = []
    for held in range(len(cameras)):
        rest = [c for c in range(len(cameras)) if c != held]
        xyz = triangulate(cameras.subset([cameras.names[c] for c in rest]), xy[rest],
                          score[rest] * good[rest] if weighted else None, PLAIN_DLT)
        seen = cameras.subset([cameras.names[held]]).project(xyz)[0]
        d = np.linalg.norm(seen - xy[held], axis=-1)
        out.append(float(np.nanmedian(d)))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2, help="processes (default 2)")
    parser.add_argument("--skip-baselines", action="store_true", help="only time mitori's default")
    args = parser.parse_args()
    demo = pose2sim("0.10.49") / "Demo_SinglePerson"
    old = pose2sim("0.4.15") / "Demo"
    videos = [demo / "videos" / f"{c}.mp4" for c in CAMERAS]
    out = cache_dir() / "bench" / "blazepose"
    print(f"load average at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores (timings are noisy when "
          "other work runs)")
    rows = speed_rows(videos, out, args.jobs, not args.skip_baselines)
    summaries = rows[0][2]
    print(f"\n{'camera':<8} {'frames':>6} {'person':>8} {'mean conf':>9} {'frames/s':>9} {'L/R fixed':>9}")
    for c, s in zip(CAMERAS, summaries):
        print(f"{c:<8} {s['frames']:>6d} {100 * s['detection_rate']:>7.1f}% {s['mean_score']:>9.3f} "
              f"{s['frames_per_s']:>9.1f} {100 * s['sides_swapped'] / s['frames']:>8.1f}%")
    total = sum(s["frames"] for s in summaries)
    print(f"\n{'run':<40} {'wall (s)':>8} {'frames/s':>9} {'x baseline':>10}")
    base = rows[-1][1]
    for label, seconds, _ in rows:
        print(f"{label:<40} {seconds:>8.2f} {total / seconds:>9.1f} {base / seconds:>10.2f}")

    cameras = CameraGroup.load(old / "calibration" / "Calib_qualisys.toml")
    for name, s in zip(cameras.names, summaries):
        policy = match_calibration_size(s["image_wh"], cameras.image_wh[cameras.names.index(name)], name)
        if policy.warning:
            print(f"note: {policy.warning}")
    # people across views chosen by geometry, as mitori triangulate reads them (the OpenPose JSON has frames
    # with several people; BlazePose keeps one)
    common = dict(fps=60.0, joints=LIMB_JOINTS, cameras=cameras, choose_people=choose_people)
    ours = read_tracks({n: out / f"{c}.npz" for n, c in zip(cameras.names, CAMERAS)}, **common)
    openpose = read_tracks({n: old / "pose" / f"cam{k + 1}_json" for k, n in enumerate(cameras.names)},
                           layout="BODY_25B", **common)
    sets = [("BlazePose (mitori)", ours), ("OpenPose JSON", openpose)]
    if not args.skip_baselines:
        raw = out / "baselines" / "sides_as_detected"
        detect_all(videos, raw, DetectConfig(fix_sides=False, contact_sheet=False), jobs=args.jobs, progress=False)
        files = {n: raw / f"{c}.npz" for n, c in zip(cameras.names, CAMERAS)}
        sets.insert(1, ("BlazePose, L/R as found", read_tracks(files, **common)))
    print(f"\nleave-one-camera-out error (px, median per held-out camera; 12 limb joints, score >= {MIN_SCORE})")
    print(f"{'detections':<24} {'triangulation':<14} " + " ".join(f"{n:>7}" for n in cameras.names) + f" {'mean':>7}")
    for label, tracks in sets:
        for weighted in (False, True):
            errs = leave_one_out(cameras, tracks.xy, tracks.score, weighted)
            method = "weighted DLT" if weighted else "plain DLT"
            print(f"{label:<24} {method:<14} " + " ".join(f"{e:>7.2f}" for e in errs) + f" {np.mean(errs):>7.2f}")
    print(f"\ndetections cached in {out}")


if __name__ == "__main__":
    main()

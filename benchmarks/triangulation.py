"""Triangulation speed and accuracy, side by side on the same synthetic data.

    python benchmarks/triangulation.py [--frames 1000] [--long-frames 10000] [--cameras 4]
        [--sweep 10000,100000,1000000,4000000] [--anipose-python /work/venv-anipose/bin/python]

Rows: a per-point numpy SVD DLT loop (the baseline a user would write), mitori's plain DLT (undistortion
included), DLT + Gauss-Newton, ``triangulate_robust`` (points with errors, inliers and covariances) and
the default ``triangulate()`` (points only) on 5 % outliers, temporal refinement (on a 10 000-frame clip), and
aniposelib's ``triangulate`` / ``triangulate_ransac`` when aniposelib is importable. Data: a 4-camera ring with lens
distortion, 17 joints of a batting swing, 1 px noise, 5 % gross outliers for the robust rows. Prints a table:
points/s, mean and p95 3D error, and the speed ratio to the baseline.

The size sweep (``--sweep``): the same clip repeated and re-noised up to each size, triangulated by mitori's
plain DLT, by its default ``triangulate()`` (noise gate, one Gauss-Newton step), by ``triangulate_robust``
(the same points with errors, inliers and covariances: the path of ``triangulate_tracks``, the CLI and the run),
the default on the numpy kernels (the fallback where the C kernel of ``triangulate/_kernels.c`` was not built;
the run asserts that both give the same points within 1e-9 m, on the real-data row too), and by aniposelib's
``CameraGroup.triangulate`` (undistortion included) run in its own virtual environment as a subprocess on the
same points and cameras (``--anipose-python``; ``pip install aniposelib`` there). CPU time
(``time.process_time``, all threads), best of 2 at every size, for both (the machine is shared); points/s,
the ratio to aniposelib and to the smallest size (1.0 = linear cost). A real-data row follows (``--no-real``:
none): the Pose2Sim demo's shipped OpenPose tracks with its Qualisys calibration, frames tiled to 1 M points.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from mitori.synthetic import batting_swing, body_proportions, observe, ring_rig
from triangulate import kernels, refine_clip, triangulate, triangulate_robust
from triangulate.config import TriangulateConfig
from triangulate.observations import prepare, whitening


def baseline_dlt(cameras, xy):
    """A straightforward per-point loop: undistort, stack rows, SVD."""
    u = cameras.undistort(xy).reshape(len(cameras), -1, 2)
    P = cameras.cam_from_world
    out = np.full((u.shape[1], 3), np.nan)
    for n in range(u.shape[1]):
        rows = []
        for c in range(len(cameras)):
            x, y = u[c, n]
            if np.isfinite(x):
                rows += [x * P[c, 2] - P[c, 0], y * P[c, 2] - P[c, 1]]
        if len(rows) >= 4:
            v = np.linalg.svd(np.array(rows))[2][-1]
            out[n] = v[:3] / v[3]
    return out.reshape(xy.shape[1:-1] + (3,))


def timed(fn, repeats=3):
    """Best CPU time (``time.process_time``: all threads, not the wait for a busy machine's cores)."""
    best, result = np.inf, None
    for _ in range(repeats):
        start = time.process_time()
        result = fn()
        best = min(best, time.process_time() - start)
    return result, best


def errors_mm(xyz, truth):
    e = np.linalg.norm(xyz - truth, axis=-1) * 1000
    return float(np.nanmean(e)), float(np.nanpercentile(e, 95))


def clip(rig, frames, seed, outliers):
    body = body_proportions(1.75)
    swing = batting_swing(body, seed=seed)
    reps = int(np.ceil(frames / swing.n_frames))
    xyz = np.concatenate([swing.xyz, swing.xyz[::-1]] * reps)[:frames]     # back and forth: smooth, long
    from triangulate.motion import Motion3D

    motion = Motion3D(xyz, swing.joint_names, swing.fps)
    return motion, observe(rig, motion, noise_px=1.0, outlier_rate=outliers, seed=seed + 1)


def anipose_rows(rig, tracks, truth):
    try:
        from aniposelib.cameras import Camera
        from aniposelib.cameras import CameraGroup as AniGroup
    except ImportError:
        return [("aniposelib triangulate", None, None, None), ("aniposelib triangulate_ransac", None, None, None)]
    cams = [Camera(matrix=rig.K[c], dist=rig.dist[c], rvec=_rvec(rig.R[c]), tvec=rig.t[c], name=rig.names[c])
            for c in range(len(rig))]
    group = AniGroup(cams)
    pts = tracks.xy.reshape(len(rig), -1, 2)
    rows = []
    X, dt = timed(lambda: group.triangulate(pts, progress=False), 1)
    rows.append(("aniposelib triangulate", pts.shape[1] / dt, *errors_mm(X.reshape(truth.shape), truth)))
    n = min(pts.shape[1], 2000)
    X, dt = timed(lambda: group.triangulate_ransac(pts[:, :n], progress=False)[0], 1)
    rows.append(("aniposelib triangulate_ransac", n / dt, *errors_mm(X, truth.reshape(-1, 3)[:n])))
    return rows


def _rvec(R):
    import cv2

    return cv2.Rodrigues(R)[0].ravel()


ANIPOSE_SCRIPT = """
import json, sys, time
import numpy as np
from aniposelib.cameras import Camera, CameraGroup
d = np.load(sys.argv[1])
cams = [Camera(matrix=d["K"][c], dist=d["dist"][c], rvec=d["rvec"][c], tvec=d["t"][c], name=str(c))
        for c in range(len(d["K"]))]
group = CameraGroup(cams)
out = {}
for n in json.loads(sys.argv[2]):
    pts = d["xy"][:, :n]
    best = float("inf")
    for _ in range(2):
        start = time.process_time()
        X = group.triangulate(pts, undistort=True, progress=False)
        best = min(best, time.process_time() - start)
    out[n] = [best, float(np.nanmean(np.linalg.norm(X - d["truth"][:n], axis=-1)))]
print(json.dumps(out))
"""


def _sweep_data(rig, n_max: int, seed: int = 7):
    """``n_max`` points: the swing clip repeated, 1 px noise drawn afresh, flattened to (C, N, 2)."""
    motion, _ = clip(rig, 1000, 0, 0.0)
    truth = motion.xyz.reshape(-1, 3)
    reps = -(-n_max // len(truth))
    truth = np.tile(truth, (reps, 1))[:n_max]
    rng = np.random.default_rng(seed)
    xy = rig.project(truth) + rng.normal(0, 1.0, (len(rig), n_max, 2))
    return truth, xy


def _anipose_sweep(python: str, rig, truth, xy, sizes) -> dict[int, tuple[float, float]] | None:
    if not python or not Path(python).exists():
        return None
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "points.npz")
        np.savez(path, K=rig.K, dist=rig.dist, rvec=np.array([_rvec(R) for R in rig.R]), t=rig.t, xy=xy,
                 truth=truth)
        proc = subprocess.run([python, "-c", ANIPOSE_SCRIPT, path, json.dumps(sizes)], capture_output=True,
                              text=True, env=dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1"))
    if proc.returncode != 0:
        print(f"aniposelib failed: {proc.stderr.strip().splitlines()[-1:]}")
        return None
    return {int(k): tuple(v) for k, v in json.loads(proc.stdout.strip().splitlines()[-1]).items()}


def _rates(cams, xy, score, repeats: int):
    """The default's points and the best CPU times of the plain DLT, the default, the default on the numpy
    kernels (checked to give the same points) and ``triangulate_robust``."""
    _, t_dlt = timed(lambda: triangulate(cams, xy, score, TriangulateConfig(robust=False, gauss_newton_iters=0)),
                     repeats)
    X, t_def = timed(lambda: triangulate(cams, xy, score), repeats)
    with kernels.numpy_only():
        X_np, t_np = timed(lambda: triangulate(cams, xy, score), repeats)
    _, t_rob = timed(lambda: triangulate_robust(cams, xy, score), repeats)
    assert np.allclose(X_np, X, rtol=0, atol=1e-9, equal_nan=True), "the C and numpy kernels disagree"
    return X, t_dlt, t_def, t_np, t_rob


def sweep(rig, sizes, anipose_python: str) -> list[str]:
    truth, xy = _sweep_data(rig, max(sizes))
    theirs = _anipose_sweep(anipose_python, rig, truth, xy, sizes) or {}
    lines = [f"Size sweep: {len(rig)} cameras, k1 = -0.2, 1 px noise; CPU time, best of 2 (of 20 at 10 k); points/s "
             f"(x 10 k: relative to the smallest size, 1.0 = linear); kernels: {kernels.which(rig)} (numpy kernels: "
             "the default on the fallback that runs where the C kernel was not built)",
             f"{'points':>10} {'DLT pts/s':>12} {'x 10 k':>7} {'default pts/s':>14} {'x 10 k':>7} "
             f"{'numpy kernels':>14} {'robust pts/s':>13} {'x 10 k':>7} "
             f"{'aniposelib pts/s':>17} {'default / anipose':>17} {'default mm':>10} {'anipose mm':>10}"]
    first = None
    for n in sizes:
        repeats = min(20, max(2, 200_000 // n))     # a 10 k call takes ~3 ms: more repeats against the noise
        X, t_dlt, t_def, t_np, t_rob = _rates(rig, xy[:, :n], None, repeats)
        first = first or (n / t_dlt, n / t_def, n / t_rob)
        mm = float(np.nanmean(np.linalg.norm(X - truth[:n], axis=-1)) * 1000)
        if n in theirs:
            t_ani, e_ani = theirs[n]
            ani = f"{n / t_ani:>17,.0f} {t_ani / t_def:>17.1f} {mm:>10.2f} {1000 * e_ani:>10.2f}"
        else:
            ani = f"{'not installed':>17} {'':>17} {mm:>10.2f}"
        lines.append(f"{n:>10,} {n / t_dlt:>12,.0f} {n / t_dlt / first[0]:>7.2f} {n / t_def:>14,.0f} "
                     f"{n / t_def / first[1]:>7.2f} {n / t_np:>14,.0f} {n / t_rob:>13,.0f} "
                     f"{n / t_rob / first[2]:>7.2f} {ani}")
    return lines


def real_row(anipose_python: str, n_points: int = 1_000_000) -> list[str]:
    """The Pose2Sim demo's shipped OpenPose JSON (4 cameras x 100 frames x 25 joints, the most confident person)
    with the Qualisys calibration, its frames tiled to ``n_points``: points/s of the plain DLT, the default,
    ``triangulate_robust`` and aniposelib (observations of score 0 are missing for all; aniposelib ignores the
    scores)."""
    import pose2sim_data as data

    from capture.cameras.group import load_qualisys
    from capture.keypoints import read_detections, tracks_from_detections

    cams = load_qualisys(data.qualisys_file())
    folders = data.openpose_folders()
    dets = [read_detections(p, layout="BODY_25B") for p in folders.values()]
    logging.disable(logging.WARNING)            # "several people in a frame ...": the most confident is kept
    try:
        tracks = tracks_from_detections(dets, tuple(folders), 60.0)
    finally:
        logging.disable(logging.NOTSET)
    c, f, j = tracks.score.shape
    reps = -(-n_points // (f * j))
    xy, score = np.tile(tracks.xy, (1, reps, 1, 1)), np.tile(tracks.score, (1, reps, 1))
    xy[score <= 0] = np.nan
    n = xy[0, ..., 0].size
    X, t_dlt, t_def, t_np, t_rob = _rates(cams, xy, score, 2)
    flat = xy.reshape(c, -1, 2)
    theirs = _anipose_sweep(anipose_python, cams, X.reshape(-1, 3), flat, [n]) or {}
    line = f"{n:>10,} {n / t_dlt:>12,.0f} {'':>7} {n / t_def:>14,.0f} {'':>7} {n / t_np:>14,.0f} {n / t_rob:>13,.0f} "
    line += f"{'':>7} "
    if n in theirs:
        t_ani, e_ani = theirs[n]
        line += f"{n / t_ani:>17,.0f} {t_ani / t_def:>17.1f} {'':>10} {1000 * e_ani:>10.2f}"
    else:
        line += f"{'not installed':>17}"
    return [f"Real-data size: the Pose2Sim demo ({c} cameras x {f} frames x {j} joints, OpenPose, Qualisys "
            f"calibration) tiled {reps}x; anipose mm: its mean distance to mitori's default", line]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=1000)
    parser.add_argument("--long-frames", type=int, default=10000)
    parser.add_argument("--cameras", type=int, default=4)
    parser.add_argument("--sweep", default="10000,100000,1000000,4000000",
                        help="comma-separated point counts of the size sweep (empty: no sweep)")
    parser.add_argument("--anipose-python", default="/work/venv-anipose/bin/python",
                        help="python of a virtual environment with aniposelib installed")
    parser.add_argument("--sweep-only", action="store_true", help="only the size sweep")
    parser.add_argument("--no-real", action="store_true",
                        help="no real-data row in the sweep (it reads the cached Pose2Sim demo)")
    args = parser.parse_args()
    if args.sweep:
        sizes = [int(float(v)) for v in args.sweep.split(",")]
        lines = sweep(ring_rig(args.cameras, seed=0, k1=-0.2), sizes, args.anipose_python)
        if not args.no_real:
            lines += real_row(args.anipose_python)
        print("\n".join(lines), end="\n\n")
    if args.sweep_only:
        return
    rig = ring_rig(args.cameras, seed=0, k1=-0.2)
    motion, clean = clip(rig, args.frames, 0, 0.0)
    _, dirty = clip(rig, args.frames, 0, 0.05)
    truth, n = motion.xyz, motion.xyz[..., 0].size
    rows = []
    sub = slice(0, max(args.frames // 10, 1))
    X, dt = timed(lambda: baseline_dlt(rig, clean.xy[:, sub]), 1)
    rows.append(("baseline: per-point SVD loop", truth[sub][..., 0].size / dt, *errors_mm(X, truth[sub])))
    dlt, dlt_gn = TriangulateConfig(robust=False, gauss_newton_iters=0), TriangulateConfig(robust=False)
    X, dt = timed(lambda: triangulate(rig, clean.xy, clean.score, dlt))
    rows.append(("mitori DLT", n / dt, *errors_mm(X, truth)))
    X, dt = timed(lambda: triangulate(rig, clean.xy, clean.score, dlt_gn))
    rows.append(("mitori DLT + 1 Gauss-Newton step", n / dt, *errors_mm(X, truth)))
    X, dt = timed(lambda: triangulate(rig, dirty.xy, dirty.score, dlt))
    rows.append(("mitori DLT, 5 % outliers", n / dt, *errors_mm(X, truth)))
    R, dt = timed(lambda: triangulate_robust(rig, dirty.xy, dirty.score))
    rows.append(("mitori robust, 5 % outliers", n / dt, *errors_mm(R.xyz, truth)))
    X, dt = timed(lambda: triangulate(rig, dirty.xy, dirty.score))
    rows.append(("mitori default triangulate(), 5 % outliers", n / dt, *errors_mm(X, truth)))
    long_motion, long_tracks = clip(rig, args.long_frames, 1, 0.0)
    tri = triangulate_robust(rig, long_tracks.xy, long_tracks.score)
    rows.append(("  (robust DLT on the long clip)", None, *errors_mm(tri.xyz, long_motion.xyz)))

    def smooth():
        obs = prepare(rig, long_tracks.xy, long_tracks.score)
        used = np.moveaxis(tri.used, 0, -1).reshape(-1, len(rig))
        return refine_clip(rig, tri.xyz, obs, whitening(rig, obs.u), used, TriangulateConfig(smooth_sigma_mm=1.5))[0]

    X, dt = timed(smooth, 1)
    rows.append((f"mitori temporal refinement ({args.long_frames} frames)", long_motion.xyz[..., 0].size / dt,
                 *errors_mm(X, long_motion.xyz)))
    rows += anipose_rows(rig, clean, truth)
    base = rows[0][1]
    print(f"{args.cameras} cameras, 17 joints, {args.frames} frames (refinement: {args.long_frames}), "
          f"1 px noise, k1 = -0.2")
    print(f"{'method':<46} {'points/s':>12} {'x baseline':>10} {'mean mm':>8} {'p95 mm':>8}")
    for name, speed, mean, p95 in rows:
        if mean is None:
            print(f"{name:<46} {'not installed':>12}")
            continue
        s = f"{speed:>12,.0f} {speed / base:>10.1f}" if speed else f"{'':>12} {'':>10}"
        print(f"{name:<46} {s} {mean:>8.2f} {p95:>8.2f}")


if __name__ == "__main__":
    main()

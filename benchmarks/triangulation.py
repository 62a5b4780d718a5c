"""Triangulation speed and accuracy, side by side on the same synthetic data.

    python benchmarks/triangulation.py [--frames 1000] [--long-frames 10000] [--cameras 4]

Rows: a per-point numpy SVD DLT loop (the baseline a user would write), mitori's plain DLT (undistortion
included), DLT + Gauss-Newton, robust, temporal refinement (on a 10 000-frame clip), and aniposelib's
``triangulate`` / ``triangulate_ransac`` when aniposelib is importable. Data: a 4-camera ring with lens
distortion, 17 joints of a batting swing, 1 px noise, 5 % gross outliers for the robust rows. Prints a table:
points/s, mean and p95 3D error, and the speed ratio to the baseline.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from mitori.synthetic import batting_swing, body_proportions, observe, ring_rig
from triangulate import refine_clip, triangulate, triangulate_robust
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
    best, result = np.inf, None
    for _ in range(repeats):
        start = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - start)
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=1000)
    parser.add_argument("--long-frames", type=int, default=10000)
    parser.add_argument("--cameras", type=int, default=4)
    args = parser.parse_args()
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

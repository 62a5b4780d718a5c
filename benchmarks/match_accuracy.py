"""Accuracy and speed of matching clicks against a teaching set (METHOD.md, "How accuracy is measured").

Library: three synthetic motions (batting swing, squat, jumping jack) by the reference body, even frames only.
Queries at odd frames: "held_out" (the same performances) and "other_body" (another performance by a body with
segments x0.85-1.15). Random broadcast cameras (azimuth 0-360, elevation -10..30 deg, 50-150 m, body 300-600 px,
full perspective), Gaussian click noise, 0-2 missing clicks, 5 % left/right-swapped frames. Per mode: right motion,
frame within +-1 (strict; and "pose", counting a frame whose true pose is as close as the +-1 neighbours', as in
static phases or poses a motion passes twice); "oracle ±1", how often the best library frame in 3D (the oracle) is
itself within ±1 frame (where it is not, the true pose is no closer to its own frames than to others, so no method
that goes by the pose can be expected to pick them) and "±1 where oracle ±1", the strict share over the queries
where it is; PA-MPJPE of the chosen pose and the oracle, mm; "camera ≤ 15°", the fitted camera's rotation within
15° of the true one; ms per query. Then clips of 6 frames 2 or 4 apart filmed by one camera: frame by frame vs
jointly (viterbi). Then speed: 1 000 and 100 000-frame libraries, with a per-frame
``scipy.optimize.least_squares`` loop as the baseline.

    python benchmarks/match_accuracy.py [--quick] [--queries N]
"""

from __future__ import annotations

import argparse
import sys
import time
import tracemalloc
import zlib

import numpy as np

from base.errors import InputError
from base.joints import COCO17, parts_for
from base.poses import rotation_angle_deg
from match.clip import match_clip
from match.config import DEFAULT, PAPER
from match.matcher import match_clicks
from match.residuals import build_targets
from match.result import Clicks
from match.run import prepare_index
from match.viewpoint import closed_form_start, project_centred
from mitori.synthetic.broadcast import frame_hit, held_out_scene, make_query, performances, random_camera
from mitori.synthetic.posing import REFERENCE_BODY
from teaching.library import Library

MODES = {
    "paper (4 line 3tap)": PAPER,
    "default": DEFAULT,
    "8 point e_n, no swap penalty": DEFAULT.model_copy(update={"score": "e_n", "swap_penalty_px": 0.0}),
    "rss none": DEFAULT.model_copy(update={"smoothing": "none"}),
    "4 point 3tap": DEFAULT.model_copy(update={"parts": 4}),
    "8 line 3tap": DEFAULT.model_copy(update={"residual": "line"}),
    "8 point none": DEFAULT.model_copy(update={"smoothing": "none"}),
    "8 point, no swap/robust": DEFAULT.model_copy(update={"swap": False, "fit.loss": "linear"}),
    "all point": DEFAULT.model_copy(update={"parts": "all"}),
    "8 normal_tangential": DEFAULT.model_copy(update={"residual": "normal_tangential"}),
    "8 point cauchy": DEFAULT.model_copy(update={"fit.loss": "cauchy"}),
    "8 point perspective": DEFAULT.model_copy(update={"fit.camera": "perspective"}),
}
NOISE_ALL = (0.0, 2.0, 5.0, 10.0)
CAMERA_OK_DEG = 15.0      # a fitted camera this close to the true one (rotation) counts as right


def batched_pa_mpjpe(pred: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """``(N, J, 3)`` poses vs ``(J, 3)`` truth -> ``(N,)`` Procrustes-aligned mean joint errors, metres."""
    p = pred - pred.mean(1, keepdims=True)
    t = truth - truth.mean(0)
    U, S, Vt = np.linalg.svd(np.einsum("jc,njd->ncd", t, p))
    d = np.sign(np.linalg.det(U @ Vt))
    D = np.stack([np.ones_like(d), np.ones_like(d), d], -1)
    R = U @ (D[..., None] * Vt)
    scale = (S * D).sum(-1) / (p ** 2).sum((1, 2))
    aligned = scale[:, None, None] * np.einsum("nij,nkj->nki", R, p)
    return np.linalg.norm(aligned - t, axis=-1).mean(-1)


def make_library(lib) -> Library:
    return Library.from_motions([m for m, _ in lib], [f for _, f in lib])


def draw_queries(motions, n, noise, seed):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        m = int(rng.integers(len(motions)))
        k = int(rng.integers(0, (motions[m].n_frames - 1) // 2)) * 2 + 1
        out.append((m, make_query(rng, motions[m], k, noise)))
    return out


def evaluate(library, motions, queries, settings, index=None):
    """Metrics of one mode over ``queries``. ``oracle_strict``: the share where the best library frame in 3D (the
    oracle) is itself within +-1 frame: how often the pose alone tells the true frame apart (still phases and
    poses a motion passes twice are where it does not)."""
    hits, t0 = [], time.perf_counter()
    for m, q in queries:
        pa = batched_pa_mpjpe(library.xyz, q.truth)
        o = int(np.argmin(pa))
        oracle = (library.motion_names[library.motion_index[o]] == q.motion
                  and abs(library.frame_index[o] - q.frame) <= 1)
        try:
            r = match_clicks(library, Clicks(q.names, q.xy, q.image_wh), settings, index)
        except InputError:                       # fewer than 3 usable parts for this mode: a miss
            hits.append((False, False, False, np.nan, pa.min(), oracle, False))
            continue
        right = r.ok and r.motion == q.motion
        strict, pose = frame_hit(motions[m], q.frame, r.teaching_frame) if right else (False, False)
        err = batched_pa_mpjpe(r.joints3d[None], q.truth)[0] if r.ok else np.nan
        turn = rotation_angle_deg(r.camera.R, q.rotation) if r.ok else 180.0
        hits.append((right, strict, pose, err, pa.min(), oracle, turn <= CAMERA_OK_DEG))
    ms = 1000 * (time.perf_counter() - t0) / len(queries)
    h = np.array(hits, float)
    return {"right": h[:, 0].mean(), "strict": h[:, 1].mean(), "pose": h[:, 2].mean(),
            "pa": 1000 * np.nanmean(h[:, 3]), "oracle": 1000 * np.nanmean(h[:, 4]), "oracle_strict": h[:, 5].mean(),
            "camera": h[:, 6].mean(), "identifiable": h[h[:, 5] > 0, 1].mean() if (h[:, 5] > 0).any() else np.nan,
            "ms": ms}


def accuracy_table(n_queries: int, modes: dict) -> list[str]:
    lib, scenarios = held_out_scene(0)
    library = make_library(lib)
    lines = [f"library: {len(library)} frames of {list(library.motion_names)} (even frames); {n_queries} queries "
             "per row", "",
             "| scenario | mode | σ px | right motion | ±1 frame | ±1 (pose) | oracle ±1 | ±1 where oracle ±1 "
             "| PA-MPJPE mm | oracle mm | camera ≤ 15° | ms/query |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for scenario, motions in scenarios.items():
        for name, settings in modes.items():
            noises = NOISE_ALL if name in ("paper (4 line 3tap)", "default") else (5.0,)
            for noise in noises:
                queries = draw_queries(motions, n_queries, noise, seed=zlib.crc32(f"{scenario}:{noise}".encode()))
                r = evaluate(library, motions, queries, settings)
                lines.append(f"| {scenario} | {name} | {noise:g} | {100 * r['right']:.1f} % "
                             f"| {100 * r['strict']:.1f} % "
                             f"| {100 * r['pose']:.1f} % | {100 * r['oracle_strict']:.1f} % "
                             f"| {100 * r['identifiable']:.1f} % | {r['pa']:.1f} "
                             f"| {r['oracle']:.1f} | {100 * r['camera']:.1f} % | {r['ms']:.1f} |")
                print(lines[-1], flush=True)
    return lines


def clip_table(n_clips: int) -> list[str]:
    """Clips of 6 annotated frames 2 or 4 apart, filmed by one camera (σ 5 px, 0-2 missing clicks): frame by frame
    (3-tap) vs the clip's frames jointly (viterbi), for both scenarios."""
    lib, scenarios = held_out_scene(0)
    library = make_library(lib)
    lines = ["", "| clips (6 frames, one camera, σ 5 px) | frames apart | scenario | right motion | ±1 frame "
             "| ±1 (pose) |", "|---|---|---|---|---|---|"]
    modes = (("default 3tap", DEFAULT), ("default viterbi", DEFAULT.model_copy(update={"smoothing": "viterbi"})))
    for gap in (2, 4):
        for scenario, motions in scenarios.items():
            for name, settings in modes:
                tally, n = np.zeros(3), 0
                sub = np.random.default_rng(zlib.crc32(f"clips:{scenario}:{gap}".encode()))
                for _ in range(n_clips):
                    m = int(sub.integers(len(motions)))
                    start = int(sub.integers(0, (motions[m].n_frames - 6 * gap - 2) // 2)) * 2 + 1
                    hips = motions[m].xyz[start][[COCO17.index("left_hip"), COCO17.index("right_hip")]].mean(0)
                    camera = random_camera(sub, hips)
                    qs = [make_query(sub, motions[m], start + gap * i, 5.0, swap_rate=0.0, camera=camera)
                          for i in range(6)]
                    try:
                        res = match_clip(library, [Clicks(q.names, q.xy, q.image_wh, frame=q.frame) for q in qs],
                                         60.0, settings)
                    except InputError:
                        res = [None] * len(qs)
                    for q, r in zip(qs, res):
                        right = r is not None and r.motion == q.motion
                        s, p = frame_hit(motions[m], q.frame, r.teaching_frame) if right else (False, False)
                        tally += (right, s, p)
                        n += 1
                t = 100 * tally / n
                lines.append(f"| {name} | {gap} | {scenario} | {t[0]:.1f} % | {t[1]:.1f} % | {t[2]:.1f} % |")
                print(lines[-1], flush=True)
    return lines


def big_library(n_frames: int, seed: int = 0) -> Library:
    """``n_frames`` rows: performances of the three motions (seeds 0..), each copy turned by a random yaw."""
    rng = np.random.default_rng(seed)
    base = np.concatenate([m.xyz for s in range(3) for m in performances(REFERENCE_BODY, s)])
    reps = -(-n_frames // len(base))
    yaw = rng.uniform(0, 2 * np.pi, reps)
    c, s = np.cos(yaw), np.sin(yaw)
    zero, one = 0 * c, 1 + 0 * c
    Rz = np.stack([np.stack([c, -s, zero], -1), np.stack([s, c, zero], -1), np.stack([zero, zero, one], -1)], -2)
    xyz = np.einsum("rij,nkj->rnki", Rz, base).reshape(-1, 17, 3)[:n_frames]
    xyz = xyz + rng.normal(0, 0.002, xyz.shape)
    names = tuple(performances(REFERENCE_BODY, 0)[0].joint_names)
    return Library(xyz, names, ("all",), np.zeros(n_frames, int), np.arange(n_frames), [60.0])


def scipy_loop(library: Library, clicks: Clicks) -> int:
    """The speed baseline: one ``scipy.optimize.least_squares`` per teaching frame (weak perspective, point
    residuals of the 8 parts, from the closed-form start), then the argmin of the final costs."""
    from scipy.optimize import least_squares
    from scipy.spatial.transform import Rotation

    targets = build_targets(clicks, parts_for(8), "point")
    cols = [library.joint_names.index(j) for j in targets.joint_names]
    costs = np.full(len(library), np.inf)
    for n in range(len(library)):
        X = library.xyz[n, cols]
        Xc = (X - X.mean(0))[None]
        R0, s0, t0 = closed_form_start(Xc, targets.xy)

        def fun(q):
            R = Rotation.from_rotvec(q[:3]).as_matrix()[None] @ R0
            return targets.residuals(project_centred(Xc, R, q[3:4], q[None, 4:]))[0]

        res = least_squares(fun, np.concatenate([np.zeros(3), np.log(s0), t0[0]]))
        costs[n] = res.cost
    return int(np.argmin(costs))


def speed_table(n_queries: int, big: int) -> list[str]:
    lines = ["", "| library | method | ms/query | vs scipy loop | index build s | index MB |",
             "|---|---|---|---|---|---|"]
    rng = np.random.default_rng(3)
    for n_frames in (1000, big):
        library = big_library(n_frames)
        t0 = time.perf_counter()
        tracemalloc.start()
        index = prepare_index(library, DEFAULT)
        peak = tracemalloc.get_traced_memory()[1] / 1e6
        tracemalloc.stop()
        build_s = time.perf_counter() - t0
        rows = rng.integers(0, n_frames, n_queries)
        queries = [make_query(rng, _as_motion(library), int(k), 5.0, swap_rate=0.0) for k in rows]
        clicks = [Clicks(q.names, q.xy, q.image_wh) for q in queries]
        match_clicks(library, clicks[0], DEFAULT, index)              # warm-up
        t0 = time.perf_counter()
        found = [match_clicks(library, c, DEFAULT, index).library_index for c in clicks]
        ours = 1000 * (time.perf_counter() - t0) / n_queries
        # The big library repeats every pose in turned copies, so the queried row itself is one of many right answers:
        # count the chosen pose when it matches the queried one (PA-MPJPE under 10 mm; copies differ by ~2 mm noise).
        hit = np.mean([batched_pa_mpjpe(library.xyz[[f]], library.xyz[k])[0] < 0.010 for f, k in zip(found, rows)])
        lines.append(f"| {n_frames} | default (index, {DEFAULT.index.candidates} candidates; queried pose found in "
                     f"{100 * hit:.0f} %) | {ours:.1f} | | {build_s:.1f} | {index.nbytes / 1e6:.0f} "
                     f"(peak build {peak:.0f}) |")
        print(lines[-1], flush=True)
        if n_frames == 1000:
            t0 = time.perf_counter()
            for c in clicks[:5]:
                match_clicks(library, c, DEFAULT)
            full = 1000 * (time.perf_counter() - t0) / 5
            t0 = time.perf_counter()
            for c in clicks[:2]:
                scipy_loop(library, c)
            base = 1000 * (time.perf_counter() - t0) / 2
            lines.append(f"| 1000 | default without index (every frame, 2 readings x 2 starts) | {full:.1f} | "
                         f"{base / full:.0f}x | | |")
            lines.append(f"| 1000 | scipy least_squares loop (1 reading, 1 start) | {base:.0f} | 1x | | |")
            lines.append(f"| 1000 | default with index: speed-up over the scipy loop | | {base / ours:.0f}x | | |")
            print("\n".join(lines[-3:]), flush=True)
    return lines


def _as_motion(library: Library):
    from triangulate.motion import Motion3D

    return Motion3D(library.xyz, library.joint_names, 60.0, library.motion_names[0])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer queries and a 20 000-frame big library")
    parser.add_argument("--queries", type=int, help="queries per table row (default 60, quick 20)")
    args = parser.parse_args(argv)
    n = args.queries or (20 if args.quick else 60)
    lines = accuracy_table(n, MODES)
    lines += clip_table(8 if args.quick else 20)
    lines += speed_table(5 if args.quick else 10, 20_000 if args.quick else 100_000)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Accuracy and speed of matching clicks against a teaching set (METHOD.md, "How accuracy is measured"; issue 14's
floors).

Scenes, each a library and queries whose frame **is in the library but performed by another body** (every segment
x U(0.88, 1.12)):

- ``synthetic``: the batting swing, squat and jumping jack of :mod:`mitori.synthetic` by the reference body (even
  frames at 60 fps); queries: the same performances by another body.
- ``mocap``: real motion capture (``benchmarks/mocap_data.py``: LAFAN1-shaped clips, Blender rigify, a Biovision
  and a Mixamo clip; windows of <= 600 frames at 24-30 fps, 2 324 rows); queries: a library frame retargeted to
  another body (each bone of the joint-centre tree scaled).

Cameras: random azimuth 0-360 deg, elevation -10..30 deg, full perspective, ``far`` 30-100 m (the body 300-600 px of
1080) or ``near`` 3-10 m (500-950 px); clicks: the 12 limb joints, σ 5 px, 0-2 missing, 5 % left/right swapped.
Columns: right motion; ±1 frame (strict) and ±1 (pose: a frame whose pose in the query's performance is as close
as frame k's ±1 neighbours); PA-MPJPE of the chosen pose on the limb joints and the oracle's (the best library frame
in 3D), mm; camera within 5° (rotation of the fitted camera to the true one); index: the share of queries where
the exact search's choice is among the index's candidates (recall); ms/query (CPU). Then clips of 6 frames (one
camera) frame by frame vs jointly, and speed (1 000, 100 000 rows; 100 000 rows of 10 mocap motions x 100 bodies).

    python benchmarks/match_accuracy.py [--quick] [--queries N]
"""

from __future__ import annotations

import argparse
import sys
import time
import zlib
from pathlib import Path

import numpy as np

from base.errors import InputError
from base.joints import LIMB_JOINTS, mirror_name, parts_for
from base.poses import rotation_angle_deg
from match.config import DEFAULT, PAPER, applied_smoothing
from match.index import CoarseIndex
from match.matcher import frame_score, match_clicks, readings, score_frames, smooth_scores
from match.residuals import build_targets
from match.result import Clicks
from match.shortlist import Shortlist
from match.viewpoint import closed_form_start, fit_viewpoint, project_centred, resolve_camera
from mitori.synthetic import body_proportions, broadcast_camera
from mitori.synthetic.broadcast import QUERY_SEGMENTS, performances
from mitori.synthetic.posing import REFERENCE_BODY
from teaching.library import Library
from triangulate.motion import Motion3D

MODES = {
    "paper (4 line 3tap)": PAPER,
    "default": DEFAULT,
    "default, weak camera": DEFAULT.model_copy(update={"fit.camera": "weak"}),
    "default, index off": DEFAULT.model_copy(update={"index.mode": "off"}),
}
#: First-stage sizes whose recall is tabulated: the exact search's best (row, reading) among the K best pairs.
RECALL_K = (4, 8, 16, 24, 32, 48, 64, 128)
CAMERA_OK_DEG = 5.0
DISTANCES = {"far": ((30.0, 100.0), (300.0, 600.0)), "near": ((3.0, 10.0), (500.0, 950.0))}
SCALE_RANGE = (0.88, 1.12)
CACHE = Path.home() / ".cache" / "mitori" / "bench"
MOCAP_WINDOW = 600

#: The joint-centre tree used to retarget a pose: joint -> (parent, the segment whose scale its bone takes).
TREE = (("left_hip", "pelvis", "hip_width"), ("right_hip", "pelvis", "hip_width"),
        ("left_knee", "left_hip", "thigh"), ("right_knee", "right_hip", "thigh"),
        ("left_ankle", "left_knee", "shank"), ("right_ankle", "right_knee", "shank"),
        ("left_toe", "left_ankle", None), ("right_toe", "right_ankle", None),
        ("neck", "pelvis", "trunk"), ("head", "neck", None), ("head_top", "head", None),
        ("left_clavicle", "neck", "shoulder_width"), ("right_clavicle", "neck", "shoulder_width"),
        ("left_shoulder", "left_clavicle", "shoulder_width"), ("right_shoulder", "right_clavicle", "shoulder_width"),
        ("left_elbow", "left_shoulder", "upper_arm"), ("right_elbow", "right_shoulder", "upper_arm"),
        ("left_wrist", "left_elbow", "forearm"), ("right_wrist", "right_elbow", "forearm"))


def retarget(xyz: np.ndarray, names, scales: dict) -> np.ndarray:
    """``(F, J, 3)`` joints (with ``pelvis``; COCO-style sets get pelvis/neck as hip/shoulder midpoints) with each
    bone of :data:`TREE` scaled by ``scales[segment]``; the pelvis stays where it was."""
    names = list(names)
    pos = {n: xyz[:, i] for i, n in enumerate(names)}
    if "pelvis" not in pos:
        pos["pelvis"] = (pos["left_hip"] + pos["right_hip"]) / 2
    if "neck" not in pos:
        pos["neck"] = (pos["left_shoulder"] + pos["right_shoulder"]) / 2
    new = {"pelvis": pos["pelvis"]}
    for joint, parent, seg in TREE:
        if joint not in pos:
            continue
        while parent not in pos:                      # e.g. no clavicle: the shoulder hangs off the neck
            parent = {"left_clavicle": "neck", "right_clavicle": "neck", "head": "neck"}[parent]
        new[joint] = new[parent] + scales.get(seg, 1.0) * (pos[joint] - pos[parent])
    out = xyz.copy()
    for i, n in enumerate(names):
        out[:, i] = new.get(n, pos[n])
    return out


def other_scales(rng) -> dict:
    return dict(zip(QUERY_SEGMENTS, rng.uniform(*SCALE_RANGE, len(QUERY_SEGMENTS))))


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


def mocap_motions() -> list[Motion3D]:
    """The mocap windows (<= :data:`MOCAP_WINDOW` frames from frame 300 of each clip), cached as NPZ."""
    path = CACHE / f"mocap_windows_{MOCAP_WINDOW}.npz"
    if not path.is_file():
        from benchmarks.mocap_data import load_clips

        CACHE.mkdir(parents=True, exist_ok=True)
        clips = load_clips()
        arrays = {}
        for name, m in clips.items():
            start = 300 if m.n_frames > 300 + MOCAP_WINDOW else 0
            arrays[f"{name}/xyz"] = m.xyz[start:start + MOCAP_WINDOW]
            arrays[f"{name}/names"] = np.array(m.joint_names)
            arrays[f"{name}/fps"] = np.array(m.fps)
        np.savez(path, **arrays)
    with np.load(path) as z:
        names = sorted({k.split("/")[0] for k in z.files})
        return [Motion3D(z[f"{n}/xyz"], tuple(str(j) for j in z[f"{n}/names"]), float(z[f"{n}/fps"]), n)
                for n in names]


def scene(name: str):
    """``(library, motions, performer(m, rng) -> Motion3D of another body, frames(m) -> query frames)``."""
    if name == "synthetic":
        teach = performances(REFERENCE_BODY, 0)
        lib = Library.from_motions([Motion3D(m.xyz[::2], m.joint_names, m.fps, m.name) for m in teach],
                                   [np.arange(0, m.n_frames, 2) for m in teach])

        def perform(m, rng):
            return performances(body_proportions(1.75, other_scales(rng)), 0)[m]

        return lib, teach, perform, lambda m: np.arange(0, teach[m].n_frames, 2)
    motions = mocap_motions()
    lib = Library.from_motions(motions)

    def perform(m, rng):
        src = motions[m]
        return Motion3D(retarget(src.xyz, src.joint_names, other_scales(rng)), src.joint_names, src.fps, src.name)

    return lib, motions, perform, lambda m: np.arange(motions[m].n_frames)


def draw_camera(rng, target, distance: str):
    (d0, d1), (h0, h1) = DISTANCES[distance]
    return broadcast_camera(azimuth_deg=rng.uniform(0, 360), elevation_deg=rng.uniform(-10, 30),
                            distance_m=rng.uniform(d0, d1), body_height_px=rng.uniform(h0, h1),
                            target=target + rng.normal(0, 0.2, 3))


def clicks_of(rng, motion: Motion3D, k: int, camera, noise=5.0, max_missing=0, swap_rate=0.0):
    """``(Clicks, true rotation)`` of frame k's limb joints seen by ``camera``."""
    idx = [motion.joint_names.index(j) for j in LIMB_JOINTS]
    xy = camera.project(motion.xyz[k, idx])[0] + rng.normal(0, noise, (len(idx), 2))
    w, h = camera.image_wh[0]
    xy = np.clip(xy, -0.5, np.array([w, h]) - 0.51)
    keep = np.sort(rng.permutation(len(idx))[: len(idx) - rng.integers(0, max_missing + 1)])
    names = tuple(LIMB_JOINTS[i] for i in keep)
    if rng.random() < swap_rate:
        names = tuple(mirror_name(n) for n in names)
    return Clicks(names, xy[keep], (int(w), int(h)), frame=k), np.asarray(camera.cam_from_world)[0, :, :3]


def hips(motion, k):
    return motion.xyz[k, [motion.joint_names.index("left_hip"), motion.joint_names.index("right_hip")]].mean(0)


def frame_hit(motion: Motion3D, k: int, chosen: int) -> tuple[bool, bool]:
    """``(strict, pose)``: chosen within +-1 of k; or its pose in the query's performance no farther from frame k's
    than k's neighbours are (a still phase, a pose the motion passes twice)."""
    if abs(chosen - k) <= 1:
        return True, True
    if not 0 <= chosen < motion.n_frames:
        return False, False
    d = lambda a: np.nanmean(np.linalg.norm(motion.xyz[a] - motion.xyz[k], axis=-1))  # noqa: E731
    step = max(d(j) for j in (k - 1, k + 1) if 0 <= j < motion.n_frames)
    return False, bool(d(chosen) <= step)


def draw_queries(scene_name: str, distance: str, n: int, messy: dict | None = None):
    library, motions, perform, frames = scene(scene_name)
    rng = np.random.default_rng(zlib.crc32(f"{scene_name}:{distance}".encode()))
    out = []
    for _ in range(n):
        m = int(rng.integers(len(motions)))
        body = perform(m, rng)
        k = int(rng.choice(frames(m)))
        camera = draw_camera(rng, hips(body, k), distance)
        clicks, rotation = clicks_of(rng, body, k, camera, **(messy or {}))
        out.append((m, body, k, clicks, rotation, camera, frames(m)))
    return library, out


def ideal_hit(query) -> tuple[bool, bool]:
    """The ideal observer: knows the camera and the performer's body, and picks the library frame whose true
    projection is nearest the clicks. Where it misses, the clicks (σ 5 px) cannot tell the frame from its
    neighbours: the ceiling of any method that reads the clicks."""
    m, body, k, clicks, rotation, camera, frames = query
    cols = [body.joint_names.index(j) for j in clicks.joint_names]
    proj = camera.project(body.xyz[frames][:, cols])[0]                      # (F, K, 2)
    best = int(frames[np.argmin(((proj - clicks.xy) ** 2).sum((1, 2)))])
    return frame_hit(body, k, best)


def limb_cols(library):
    return [library.joint_names.index(j) for j in LIMB_JOINTS]


def shortlist_for(conf, indexes: dict):
    """The shortlist ``conf`` uses on this library (``indexes``: kind -> built shortlist), or None."""
    return indexes[conf.index.kind] if conf.index.use(len(indexes["cascade"].valid)) else None


def evaluate(library, queries, conf, indexes):
    cols, rows = limb_cols(library), []
    t0 = time.process_time()
    for m, body, k, clicks, rotation, *_ in queries:
        truth = body.xyz[k, [body.joint_names.index(j) for j in LIMB_JOINTS]]
        try:
            r = match_clicks(library, clicks, conf, shortlist_for(conf, indexes))
        except InputError:
            rows.append((False, False, False, np.nan, False, np.nan))
            continue
        right = r.ok and r.motion == body.name
        strict, pose = frame_hit(body, k, r.teaching_frame) if right else (False, False)
        err = batched_pa_mpjpe(r.joints3d[None][:, cols], truth)[0] if r.ok else np.nan
        turn = rotation_angle_deg(r.camera.R, rotation) if r.ok else 180.0
        rows.append((right, strict, pose, err, turn <= CAMERA_OK_DEG, turn))
    ms = 1000 * (time.process_time() - t0) / len(queries)
    h = np.array(rows, float)
    return {"right": h[:, 0].mean(), "strict": h[:, 1].mean(), "pose": h[:, 2].mean(), "pa": 1000 * np.nanmean(h[:, 3]),
            "camera": h[:, 4].mean(), "turn": np.nanmedian(h[:, 5]), "ms": ms}


def cascade_rank(shortlist: Shortlist, clicks: Clicks, best: int, reading: int, conf=DEFAULT) -> int:
    """How many (row, reading) pairs the cascade ranks before the exact search's best pair (0: first); the
    cascade proposes it when this is below ``conf.index.candidates``."""
    ranked = shortlist.ranked(readings(clicks, conf), conf, resolve_camera(conf.fit, clicks.xy, clicks.image_wh,
                                                                            clicks.focal_px))
    return int((ranked.ravel() < ranked[reading, best]).sum()) if np.isfinite(ranked[reading, best]) else 10 ** 9


def oracle_and_recall(library, queries, indexes):
    """Oracle PA-MPJPE (mm, limb joints); the similarity index's recall (the exact search's choice among its
    candidates); and per query the cascade's rank of the exact search's best pair (:func:`cascade_rank`)."""
    cols, errs, recall, ranks = limb_cols(library), [], [], []
    for m, body, k, clicks, rotation, *_ in queries:
        truth = body.xyz[k, [body.joint_names.index(j) for j in LIMB_JOINTS]]
        errs.append(np.nanmin(batched_pa_mpjpe(library.xyz[:, cols], truth)))
        exact = score_frames(library, clicks, DEFAULT, None)
        best = int(np.argmin(exact.ranked))
        cand = indexes["similarity"].candidates(readings(clicks, DEFAULT), DEFAULT.index.candidates)
        recall.append(best in cand)
        ranks.append(cascade_rank(indexes["cascade"], clicks, best, int(exact.reading[best])))
    return 1000 * float(np.mean(errs)), float(np.mean(recall)), ranks


def recall_line(label: str, ranks) -> str:
    ranks = np.asarray(ranks)
    cells = " | ".join(f"{100 * np.mean(ranks < k):.1f} %" for k in RECALL_K)
    return f"| {label} | {len(ranks)} | {cells} | {ranks.max()} |"


def recall_header() -> list[str]:
    return ["", "| cascade first stages: the exact search's best (row, reading) among the K best pairs | queries | "
            + " | ".join(f"K = {k}" for k in RECALL_K) + " | worst rank |",
            "|---|---|" + "---|" * len(RECALL_K) + "---|"]


MESSY = {"max_missing": 2, "swap_rate": 0.05}


def accuracy_table(n_queries: int) -> list[str]:
    lines = ["| scene | camera | mode | right motion | ±1 frame | ±1 (pose) | ideal ±1 (pose) | PA-MPJPE mm "
             "| oracle mm | camera ≤ 5° | median camera error ° | cascade recall (similarity index's) | ms/query |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    recall_lines, every = recall_header(), []
    for scene_name in ("synthetic", "mocap"):
        for distance, messy in (("far", None), ("near", None), ("far", MESSY)):
            library, queries = draw_queries(scene_name, distance, n_queries, messy)
            indexes = {"cascade": Shortlist.build(library), "similarity": CoarseIndex.build(library)}
            oracle, recall, ranks = oracle_and_recall(library, queries, indexes)
            cascade = np.mean(np.array(ranks) < DEFAULT.index.candidates)
            ideal = np.mean([ideal_hit(q) for q in queries], axis=0)
            modes = MODES if messy is None else {"default": DEFAULT}
            label = distance + (", 0-2 missing, 5 % swapped" if messy else "")
            recall_lines.append(recall_line(f"{scene_name} ({len(library)} rows), {label}", ranks))
            every += ranks
            for name, conf in modes.items():
                r = evaluate(library, queries, conf, indexes)
                used = f"{100 * cascade:.1f} % ({100 * recall:.1f} %)" if conf.index.use(len(library)) else "(off)"
                lines.append(f"| {scene_name} ({len(library)} rows) | {label} | {name} | {100 * r['right']:.1f} % "
                             f"| {100 * r['strict']:.1f} % | {100 * r['pose']:.1f} % "
                             f"| {100 * ideal[0]:.0f} ({100 * ideal[1]:.0f}) % | {r['pa']:.1f} | {oracle:.1f} "
                             f"| {100 * r['camera']:.1f} % | {r['turn']:.1f} | {used} | {r['ms']:.0f} |")
                print(lines[-1], flush=True)
    recall_lines.append(recall_line("all of the above", every))
    print("\n".join(recall_lines), flush=True)
    return lines + recall_lines


def ceiling_table(n_queries: int) -> list[str]:
    """What σ 5 px clicks allow at best: the ideal observer's ±1 (true camera and body) and the camera fitted to
    the true pose of the true body (the camera floor's ceiling)."""
    from match.viewpoint import fit_viewpoint, resolve_camera

    lines = ["", "| ceilings (σ 5 px, all 12 clicks) | camera | ideal ±1 (pose) | camera ≤ 5° fitted to the true pose "
             "| its median ° |", "|---|---|---|---|---|"]
    for scene_name in ("synthetic", "mocap"):
        for distance in DISTANCES:
            _, queries = draw_queries(scene_name, distance, n_queries)
            ideal = np.mean([ideal_hit(q) for q in queries], axis=0)
            errs = []
            for m, body, k, clicks, rotation, *_ in queries:
                t = build_targets(clicks, parts_for(8), "point")
                X = body.xyz[k, [body.joint_names.index(j) for j in t.joint_names]][None]
                fit = fit_viewpoint(X, t, resolve_camera(DEFAULT.fit, clicks.xy, clicks.image_wh))
                errs.append(rotation_angle_deg(fit.R[0], rotation))
            errs = np.array(errs)
            lines.append(f"| {scene_name} | {distance} | {100 * ideal[0]:.0f} ({100 * ideal[1]:.0f}) % "
                         f"| {100 * np.mean(errs <= CAMERA_OK_DEG):.0f} % | {np.median(errs):.1f} |")
            print(lines[-1], flush=True)
    return lines


def ideal_clip_hits(body, frames, clicks: list[Clicks], camera, step: int) -> list[tuple[bool, bool]]:
    """The ideal observer of a clip: knows the camera, the performer's body and the clip's tempo, and picks the
    start frame whose 6 true projections (``step`` apart) are nearest the clicks; per frame ``frame_hit``."""
    cols = [body.joint_names.index(j) for j in clicks[0].joint_names]
    proj = camera.project(body.xyz[:, cols])[0]                                   # (F, K, 2)
    starts = [s for s in frames if s + step * (len(clicks) - 1) < body.n_frames]
    cost = [sum(((proj[s + step * i] - c.xy) ** 2).sum() for i, c in enumerate(clicks)) for s in starts]
    best = int(starts[int(np.argmin(cost))])
    return [frame_hit(body, c.frame, best + step * i) for i, c in enumerate(clicks)]


def clip_table(n_clips: int) -> list[str]:
    """Clips of 6 frames 2 apart, one camera, σ 5 px, another body: frame by frame (3-tap) vs jointly (the
    default for frames sharing a clip id), and the ideal observer of the clip (:func:`ideal_clip_hits`)."""
    lines = ["", "| clips (6 frames 2 apart, one camera, σ 5 px) | scene | camera | right motion | ±1 frame "
             "| ±1 (pose) | ideal observer ±1 (pose) | ms/clip |", "|---|---|---|---|---|---|---|---|"]
    modes = (("frame by frame (3tap)", DEFAULT.model_copy(update={"smoothing": "3tap"}), ""),
             ("jointly (default: a clip id)", DEFAULT, "clip"))
    from match.clip import match_clip

    for scene_name in ("synthetic", "mocap"):
        library, motions, perform, frames = scene(scene_name)
        indexes = {"cascade": Shortlist.build(library), "similarity": CoarseIndex.build(library)}
        for distance in DISTANCES:
            for name, conf, clip in modes:
                rng = np.random.default_rng(zlib.crc32(f"clips:{scene_name}:{distance}".encode()))
                tally, n, spent, ideal = np.zeros(3), 0, 0.0, []
                for _ in range(n_clips):
                    m = int(rng.integers(len(motions)))
                    body = perform(m, rng)
                    f = frames(m)
                    step = int(f[1] - f[0]) * 2
                    start = int(rng.integers(f[0], f[-1] - 6 * step))
                    start -= (start - f[0]) % (f[1] - f[0])
                    camera = draw_camera(rng, hips(body, start), distance)
                    qs = [clicks_of(rng, body, start + step * i, camera, swap_rate=0.0)[0] for i in range(6)]
                    ideal += ideal_clip_hits(body, f, qs, camera, step)
                    t0 = time.process_time()
                    try:
                        res = match_clip(library, qs, body.fps, conf, shortlist_for(conf, indexes), clip)
                    except InputError:
                        res = [None] * 6
                    spent += time.process_time() - t0
                    for q, r in zip(qs, res):
                        right = r is not None and r.motion == body.name
                        s, p = frame_hit(body, q.frame, r.teaching_frame) if right else (False, False)
                        tally += (right, s, p)
                        n += 1
                t, best = 100 * tally / n, 100 * np.mean(ideal, axis=0)
                lines.append(f"| {name} | {scene_name} | {distance} | {t[0]:.1f} % | {t[1]:.1f} % | {t[2]:.1f} % "
                             f"| {best[0]:.0f} ({best[1]:.0f}) % | {1000 * spent / n_clips:.0f} |")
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


def _as_motion(library: Library):
    from triangulate.motion import Motion3D

    return Motion3D(library.xyz, library.joint_names, 60.0, library.motion_names[0])


def bodies_library(n_motions=10, frames=100, bodies=100, seed=0):
    """``n_motions`` mocap excerpts of ``frames`` frames, each performed by ``bodies`` retargeted bodies (motion
    ``<excerpt>_b<i>``), limb joints only: every pose recurs ``bodies`` times with small differences."""
    rng = np.random.default_rng(seed)
    src = mocap_motions()
    excerpts = []
    for m in src:
        for a in range(0, m.n_frames - frames + 1, frames * 2):
            excerpts.append(Motion3D(m.xyz[a:a + frames], m.joint_names, m.fps, f"{m.name}@{a}"))
    excerpts = excerpts[:n_motions]
    xyz, names = [], []
    for e in excerpts:
        cols = [e.joint_names.index(j) for j in LIMB_JOINTS]
        for b in range(bodies):
            xyz.append(retarget(e.xyz, e.joint_names, other_scales(rng))[:, cols])
            names.append(f"{e.name}_b{b:03d}")
    n = len(names)
    return (Library(np.concatenate(xyz), LIMB_JOINTS, tuple(names), np.repeat(np.arange(n), frames),
                    np.tile(np.arange(frames), n), np.full(n, excerpts[0].fps)), excerpts)


def _timed(library, clicks, conf, index):
    t0 = time.process_time()
    found = [match_clicks(library, c, conf, index) for c in clicks]
    return found, 1000 * (time.process_time() - t0) / len(clicks)


def exact_search(library: Library, clicks: Clicks, conf=DEFAULT, block: int = 5000) -> tuple[int, int, float]:
    """The exact search (every row fitted, as :func:`match.matcher.score_frames` without a shortlist), in blocks
    of rows to bound memory: ``(best row, its reading, CPU ms)``."""
    t0 = time.process_time()
    conf = applied_smoothing(conf)
    targets = readings(clicks, conf)
    fit = resolve_camera(conf.fit, clicks.xy, clicks.image_wh, clicks.focal_px)
    e = np.full((len(targets), len(library)), np.inf)
    for r, t in enumerate(targets):
        cols = [library.joint_names.index(j) for j in t.joint_names]
        for a in range(0, len(library), block):
            done = fit_viewpoint(library.xyz[a:a + block][:, cols], t, fit)
            e[r, a:a + block] = frame_score(done, conf.score) + (conf.swap_penalty_px if r == 1 else 0.0)
    reading = np.argmin(e, axis=0)
    ranked = smooth_scores(e[reading, np.arange(len(library))], library.motion_index, conf.smoothing)
    best = int(np.argmin(ranked))
    return best, int(reading[best]), 1000 * (time.process_time() - t0)


def cached_exact(name: str, library: Library, clicks: list[Clicks]) -> list[tuple[int, int, float]]:
    """:func:`exact_search` of each query, cached under :data:`CACHE` by ``name`` (30 s a query at 100 000 rows)."""
    import pickle

    path = CACHE / f"exact_{name}_{len(clicks)}q.pkl"
    if path.is_file():
        return pickle.loads(path.read_bytes())
    out = [exact_search(library, c) for c in clicks]
    CACHE.mkdir(parents=True, exist_ok=True)
    path.write_bytes(pickle.dumps(out))
    return out


def crossover_lines(n_queries: int) -> list[str]:
    """Where a shortlist pays: every row vs the cascade vs the similarity index on subsets of the mocap library."""
    lines = ["", "| library rows | every row (index off) ms | cascade ms | off / cascade | cascade finds the exact "
             "choice | similarity index ms | it finds the exact choice |", "|---|---|---|---|---|---|---|"]
    library, queries = draw_queries("mocap", "far", n_queries)
    off, on = DEFAULT.model_copy(update={"index.mode": "off"}), DEFAULT.model_copy(update={"index.mode": "on"})
    similar = on.model_copy(update={"index.kind": "similarity"})
    for n in (50, 100, 200, 400, 800, 2324):
        rows = np.unique(np.linspace(0, len(library) - 1, n).astype(int))
        sub = Library(library.xyz[rows], library.joint_names, library.motion_names, library.motion_index[rows],
                      library.frame_index[rows], library.fps)
        clicks = [q[3] for q in queries]
        exact, t_off = _timed(sub, clicks, off, None)
        via, t_on = _timed(sub, clicks, on, Shortlist.build(sub))
        old, t_old = _timed(sub, clicks, similar, CoarseIndex.build(sub))
        same = np.mean([a.library_index == b.library_index for a, b in zip(exact, via)])
        same_old = np.mean([a.library_index == b.library_index for a, b in zip(exact, old)])
        lines.append(f"| {len(sub)} | {t_off:.0f} | {t_on:.0f} | {t_off / t_on:.1f}x | {100 * same:.0f} % "
                     f"| {t_old:.0f} | {100 * same_old:.0f} % |")
        print(lines[-1], flush=True)
    return lines


def bodies_queries(n_queries: int):
    """The many-bodies library (:func:`bodies_library`) and queries: an excerpt performed by yet another body,
    seen by a far camera."""
    library, excerpts = bodies_library()
    qrng = np.random.default_rng(5)
    queries = []
    for _ in range(n_queries):
        e = excerpts[int(qrng.integers(len(excerpts)))]
        body = Motion3D(retarget(e.xyz, e.joint_names, other_scales(qrng)), e.joint_names, e.fps, e.name)
        k = int(qrng.integers(1, e.n_frames - 1))
        queries.append((body, k, clicks_of(qrng, body, k, draw_camera(qrng, hips(body, k), "far"))[0]))
    return library, excerpts, queries


def speed_table(n_queries: int, sizes: tuple[int, ...], n_exact_big: int) -> list[str]:
    """ms/query of the exact search (every row) vs the default cascade vs the similarity index, and how often each
    shortlist holds the exact search's choice; libraries of turned copies of the synthetic motions, and the
    many-bodies library. On the turned copies above 10 000 rows the exact search runs on ``n_exact_big`` queries;
    results cached."""
    lines = ["", "| library | every row ms (queries) | cascade ms | every row / cascade | cascade finds the exact "
             "choice | right answer: every row / cascade, same queries | similarity index ms (build s) | it finds "
             "the exact "
             "choice | cascade arrays MB |", "|---|---|---|---|---|---|---|---|---|"]
    rng = np.random.default_rng(3)
    cases = []
    for n_frames in sizes:
        library = big_library(n_frames)
        motion = _as_motion(library)
        ks = rng.integers(0, n_frames, n_queries)
        clicks = [clicks_of(rng, motion, int(k), draw_camera(rng, hips(motion, int(k)), "far"), swap_rate=0)[0]
                  for k in ks]
        # every pose recurs in turned copies: the queried pose counts when found (PA-MPJPE < 10 mm)
        right = lambda rows, ks=ks, lib=library: np.mean([batched_pa_mpjpe(lib.xyz[[r]], lib.xyz[k])[0] < 0.010  # noqa: E731
                                                          for r, k in zip(rows, ks)])
        cases.append((f"{n_frames}", library, clicks, right))
    library, excerpts, queries = bodies_queries(n_queries)
    ks = [(b, k) for b, k, _ in queries]
    right = lambda rows, ks=ks, lib=library: np.mean([  # noqa: E731
        lib.motion_names[lib.motion_index[r]].rsplit("_b", 1)[0] == b.name and abs(lib.frame_index[r] - k) <= 1
        for r, (b, k) in zip(rows, ks)])
    cases.append((f"{len(library)} ({len(excerpts)} mocap motions x 100 bodies)", library, [q[2] for q in queries],
                  right))
    recall_lines = recall_header()
    for name, library, clicks, right in cases:
        n_exact = n_queries if len(library) <= 10_000 or "bodies" in name else n_exact_big
        exact = cached_exact(name.split()[0] + ("b" if "bodies" in name else ""), library, clicks[:n_exact])
        shortlist = Shortlist.build(library)
        match_clicks(library, clicks[0], DEFAULT, shortlist)                  # warm-up
        found, ours = _timed(library, clicks, DEFAULT, shortlist)
        ranks = [cascade_rank(shortlist, c, b, r) for c, (b, r, _) in zip(clicks, exact)]
        t_every = np.mean([ms for *_, ms in exact])
        t0 = time.process_time()
        index = CoarseIndex.build(library)
        build_s = time.process_time() - t0
        similar = DEFAULT.model_copy(update={"index.kind": "similarity", "index.mode": "on"})
        old, t_old = _timed(library, clicks, similar, index)
        old_hit = np.mean([o.library_index == b for o, (b, *_) in zip(old, exact)])
        hit = np.mean(np.array(ranks) < DEFAULT.index.candidates)
        lines.append(f"| {name} | {t_every:.0f} ({len(exact)}) | {ours:.1f} | {t_every / ours:.0f}x "
                     f"| {100 * hit:.0f} % ({len(exact)}) | {100 * right([b for b, *_ in exact]):.0f} % / "
                     f"{100 * right([f.library_index for f in found[:len(exact)]]):.0f} % "
                     f"(all {len(found)}: {100 * right([f.library_index for f in found]):.0f} %) "
                     f"| {t_old:.0f} ({build_s:.1f}) "
                     f"| {100 * old_hit:.0f} % | {shortlist.nbytes / 1e6:.0f} |")
        print(lines[-1], flush=True)
        recall_lines.append(recall_line(name, ranks))
        if name == "1000":
            t0 = time.process_time()
            for c in clicks[:2]:
                scipy_loop(library, c)
            base = 1000 * (time.process_time() - t0) / 2
            lines.append(f"| 1000: scipy least_squares loop (1 reading, 1 start) | {base:.0f} | | {base / ours:.0f}x "
                         "| | | | | |")
            print(lines[-1], flush=True)
    print("\n".join(recall_lines), flush=True)
    return lines + recall_lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer queries, big libraries up to 10 000 rows (and the "
                                                             "many-bodies one)")
    parser.add_argument("--queries", type=int, help="queries per table row (default 60, quick 20; the speed table: 16, "
                                                    "quick 5)")
    parser.add_argument("--only", choices=("accuracy", "ceilings", "clips", "crossover", "speed"), help="one table")
    args = parser.parse_args(argv)
    n = args.queries or (20 if args.quick else 60)
    tables = {"accuracy": lambda: accuracy_table(n), "ceilings": lambda: ceiling_table(n),
              "clips": lambda: clip_table(8 if args.quick else 20),
              "crossover": lambda: crossover_lines(5 if args.quick else 10),
              "speed": lambda: speed_table(5 if args.quick else 16, (100, 1000, 10_000) if args.quick
                                           else (100, 1000, 10_000, 100_000), 2)}
    lines = []
    for name, table in tables.items():
        if args.only in (None, name):
            lines += table()
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The left/right swap check (``triangulate.swaps.fix_swaps``) on synthetic rings, one camera mirrored at a time.

    python benchmarks/swap_check.py

Rings of 3 to 6 cameras watch 60 frames of a batting swing (1 px noise); in turn each camera has frames 10-29
mirrored, either the whole person or the face alone (eyes and ears), and the check runs. A row per case where
the labels are not all restored: the mirrored observations (camera x frame x joint) before and after; then the
count of cases restored, made no worse, and made worse (a correct label mirrored).
"""

from __future__ import annotations

from base.joints import mirror_name
from capture.keypoints.tracks2d import Tracks2D
from mitori.synthetic import batting_swing, body_proportions, observe, ring_rig
from triangulate.motion import Motion3D
from triangulate.swaps import fix_swaps

RIGS = ((4, 2), (4, 5), (5, 1), (6, 3), (3, 0))    # (cameras, seed)


def mirrored(tracks: Tracks2D, camera: int, frames: slice, face_only: bool) -> Tracks2D:
    names = list(tracks.joint_names)
    perm = [names.index(mirror_name(n)) if not face_only or any(p in n for p in ("eye", "ear")) else j
            for j, n in enumerate(names)]
    xy, score = tracks.xy.copy(), tracks.score.copy()
    xy[camera, frames] = tracks.xy[camera, frames][:, perm]
    score[camera, frames] = tracks.score[camera, frames][:, perm]
    return Tracks2D(xy, score, tracks.joint_names, tracks.camera_names, tracks.fps)


def main() -> None:
    full = batting_swing(body_proportions(1.8), seed=3)
    motion = Motion3D(full.xyz[:60], full.joint_names, full.fps, "swing")
    counts = {"restored": 0, "no worse": 0, "worse": 0}
    print(f"{'cameras':>7} {'seed':>4} {'camera':>6} {'mirrored':>8} {'wrong before':>12} {'wrong after':>11}")
    for n_cameras, seed in RIGS:
        rig = ring_rig(n_cameras, seed=seed)
        tracks = observe(rig, motion, noise_px=1.0, seed=4)
        for camera in range(n_cameras):
            for face_only in (False, True):
                bad = mirrored(tracks, camera, slice(10, 30), face_only)
                xy, _, _ = fix_swaps(rig, bad.xy, bad.score, bad.joint_names)
                before = int((bad.xy != tracks.xy).any(-1).sum())
                after = int((xy != tracks.xy).any(-1).sum())
                key = "restored" if after == 0 else ("worse" if after > before else "no worse")
                counts[key] += 1
                if after:
                    print(f"{n_cameras:>7} {seed:>4} {camera:>6} {'face' if face_only else 'person':>8} "
                          f"{before:>12} {after:>11}")
    print(", ".join(f"{k}: {v}" for k, v in counts.items()), f"(of {sum(counts.values())} cases)")


if __name__ == "__main__":
    main()

"""A rig refined from the subject, or built from people alone: the Pose2Sim demo and a synthetic scene, with
aniposelib's ``bundle_adjust_iter`` side by side.

    python benchmarks/real_refine.py [--no-anipose]

Real data (issue 13's protocol): the shipped OpenPose BODY_25B JSON of pose2sim 0.4.15 and the Qualisys
calibration; every rig is refined on frames 0-49 and measured on frames 50-99 by the leave-one-camera-out error
of the plain DLT (``triangulate/holdout.py``). Rows: the Qualisys rig as it is (the baseline); refined by mitori
(solvers schur, pycolmap, scipy); refined by aniposelib (extrinsics only, run in its own venv
``/work/venv-anipose`` as a subprocess on the same observations, score >= 0.3); the same from a rig with two
cameras knocked by 3 deg and 5 cm; and the rig built from people alone (``triangulate/people_rig.py``, intrinsics
from Qualisys, the subject's height from the Qualisys triangulation of frames 0-49, since the demo does not state
it). Columns: per-camera medians, their mean, the ratio to the baseline, the metric scale against Qualisys (from
the camera centres after a similarity fit, and from the median limb lengths), the per-camera change against
Qualisys (deg / mm), CPU seconds.

Synthetic: a 4-camera ring and a squat (1 px noise), two cameras knocked by 3 deg / 5 cm, at 60 and 180 frames:
the worst camera's rotation and centre error after refinement, and time.

Refined rigs are written to ``~/.cache/mitori/bench/rigs/`` for ``real_pose2sim.py`` to pick up.
"""

from __future__ import annotations

import argparse
import logging
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pose2sim_data as data

from base.joints import PARTS_8
from capture.cameras.group import CameraGroup, load_qualisys
from capture.keypoints import read_detections, tracks_from_detections
from triangulate.config import PLAIN_DLT
from triangulate.holdout import leave_one_camera_out
from triangulate.people_rig import build_people_rig, estimate_stature
from triangulate.points import triangulate
from triangulate.selfcal import SelfCalConfig, knocked_rig, refine_rig, rig_difference

ANIPOSE_PYTHON = Path("/work/venv-anipose/bin/python")
FIT, TEST = (0, 50), (50, 100)
SOLVERS = ("schur", "pycolmap", "scipy")
_ANIPOSE_SCRIPT = r"""
import sys, time, numpy as np
from aniposelib.cameras import Camera, CameraGroup
d = np.load(sys.argv[1])
cams = [Camera(matrix=d["K"][c], dist=d["dist"][c], size=d["wh"][c], rvec=d["rvec"][c], tvec=d["tvec"][c],
               name=str(c)) for c in range(len(d["K"]))]
group = CameraGroup(cams)
np.random.seed(0)
start = time.process_time()
group.bundle_adjust_iter(d["p2ds"], only_extrinsics=True, verbose=False)
seconds = time.process_time() - start
np.savez(sys.argv[2], rvec=np.array([c.get_rotation() for c in group.cameras]),
         tvec=np.array([c.get_translation() for c in group.cameras]), seconds=seconds)
"""


def anipose_refine(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray) -> tuple[CameraGroup, float] | None:
    """aniposelib's ``bundle_adjust_iter`` (extrinsics only) on observations with score >= 0.3, in its venv."""
    import cv2

    if not ANIPOSE_PYTHON.is_file():
        return None
    p2ds = np.where((score >= 0.3)[..., None], xy, np.nan).reshape(len(cameras), -1, 2)
    rvec = np.array([cv2.Rodrigues(R)[0].ravel() for R in cameras.R])
    with tempfile.TemporaryDirectory() as tmp:
        src, out = Path(tmp) / "in.npz", Path(tmp) / "out.npz"
        np.savez(src, K=cameras.K, dist=cameras.dist, wh=cameras.image_wh, rvec=rvec, tvec=cameras.t, p2ds=p2ds)
        proc = subprocess.run([str(ANIPOSE_PYTHON), "-c", _ANIPOSE_SCRIPT, str(src), str(out)],
                              capture_output=True, text=True)
        if proc.returncode != 0:
            print(f"aniposelib failed: {proc.stderr.strip().splitlines()[-1:]}", file=sys.stderr)
            return None
        res = np.load(out)
        poses = np.stack([np.concatenate([cv2.Rodrigues(r)[0], t.reshape(3, 1)], 1)
                          for r, t in zip(res["rvec"], res["tvec"])])
        return CameraGroup(cameras.names, cameras.K, cameras.dist, poses, cameras.image_wh), float(res["seconds"])


# -- real data ------------------------------------------------------------------------------------------------
def demo_tracks():
    paths = data.openpose_folders()
    dets = [read_detections(p, layout="BODY_25B") for p in paths.values()]
    return tracks_from_detections(dets, tuple(paths), 60.0)


def _limb_lengths(cameras: CameraGroup, tracks) -> float:
    """Median over the 8 limb segments of their median length, frames 50-99, plain DLT (metres)."""
    names = list(tracks.joint_names)
    sl = slice(*TEST)
    gate = tracks.score[:, sl] >= 0.3
    xyz = triangulate(cameras, np.where(gate[..., None], tracks.xy[:, sl], np.nan), gate.astype(float), PLAIN_DLT)
    lengths = [np.nanmedian(np.linalg.norm(xyz[:, names.index(p.proximal)] - xyz[:, names.index(p.distal)], axis=-1))
               for p in PARTS_8]
    return float(np.median(lengths))


def real_rows(qualisys: CameraGroup, tracks, anipose: bool) -> list[str]:
    fit = (slice(None), slice(*FIT))
    xy, score = tracks.xy[fit], tracks.score[fit]
    base = leave_one_camera_out(qualisys, tracks, frames=TEST)
    bones0 = _limb_lengths(qualisys, tracks)
    names = tracks.camera_names
    lines = ["Pose2Sim demo, OpenPose BODY_25B JSON: leave-one-camera-out error (px, plain DLT) on frames 50-99; "
             "rigs refined on frames 0-49",
             f"{'rig':<34} " + " ".join(f"{n:>6}" for n in names) + f" {'mean':>6} {'x base':>6} {'scale':>6} "
             f"{'bones':>6} {'CPU s':>6}  change vs Qualisys per camera (deg/mm)"]

    def row(label, cams, seconds):
        loo = leave_one_camera_out(cams, tracks, frames=TEST)
        rot, mm, scale = rig_difference(qualisys, cams)
        change = " ".join(f"{r:.2f}/{m:.0f}" for r, m in zip(rot, mm))
        lines.append(f"{label:<34} " + " ".join(f"{v:>6.2f}" for v in loo.median_px) + f" {loo.mean_px:>6.2f} "
                     f"{loo.mean_px / base.mean_px:>6.3f} {scale:>6.4f} {_limb_lengths(cams, tracks) / bones0:>6.4f} "
                     f"{seconds:>6.2f}  {change}")
        return loo

    row("Qualisys, as is (baseline)", qualisys, 0.0)
    rigs = {}
    knocked = knocked_rig(qualisys, (1, 3), 3.0, 0.05, seed=0)
    for start_label, start in (("Qualisys", qualisys), ("knocked", knocked)):
        if start is knocked:
            row("knocked (cams 2, 4: 3 deg, 5 cm)", knocked, 0.0)
        for solver in SOLVERS:
            t = time.process_time()
            result = refine_rig(start, xy, score, SelfCalConfig(solver=solver))
            row(f"{start_label} + refine {solver}", result.cameras, time.process_time() - t)
            rigs[f"refined_{solver}_{'knocked' if start is knocked else 'qualisys'}"] = result.cameras
        if anipose:
            got = anipose_refine(start, xy, score)
            if got is not None:
                row(f"{start_label} + aniposelib", *got)
    t = time.process_time()
    inside = refine_rig(qualisys, tracks.xy, tracks.score).cameras
    row("Qualisys + refine on 0-99 (bound)", inside, time.process_time() - t)
    gate = score >= 0.3
    xyz = triangulate(qualisys, np.where(gate[..., None], xy, np.nan), gate.astype(float), PLAIN_DLT)
    height = estimate_stature(xyz, tracks.joint_names)
    t = time.process_time()
    people = build_people_rig(qualisys, xy, score, tracks.joint_names, height)
    row(f"people only (height {height:.3f} m)", people.cameras, time.process_time() - t)
    rigs["people_only"] = people.cameras
    lines.append("  (bound: refined on the frames it is measured on too, not the protocol: how low a refinement of "
                 "the poses can take this detector's error)")
    lines.append("  (scale: the rig's camera spread / Qualisys's after a similarity fit; bones: median limb length "
                 "triangulated with the rig / with Qualisys, frames 50-99; people only: floor at z = 0 under the "
                 f"feet; its camera heights {np.round(people.cameras.centers[:, 2], 2).tolist()} m vs Qualisys "
                 f"{np.round(qualisys.centers[:, 2], 2).tolist()} m)")
    folder = data.BENCH_CACHE / "rigs"
    folder.mkdir(parents=True, exist_ok=True)
    for name, cams in rigs.items():
        if name.startswith(("refined_schur_qualisys", "people_only")):
            cams.save(folder / f"{name}.toml", {"benchmark": "real_refine.py, fitted on frames 0-49"})
    return lines


# -- synthetic ------------------------------------------------------------------------------------------------
def synthetic_rows(anipose: bool) -> list[str]:
    from mitori.synthetic import body_proportions, observe, ring_rig, squat

    lines = ["Synthetic: 4-camera ring, a squat, 1 px noise, cameras 1 and 3 knocked by 3 deg / 5 cm; worst camera "
             "after a similarity fit to the truth",
             f"{'frames':>6} {'solver':<12} {'deg':>7} {'mm':>7} {'scale':>7} {'CPU s':>7}"]
    rig = ring_rig(4, seed=3)
    full = squat(body_proportions(1.75), seed=3)
    tracks = observe(rig, full, noise_px=1.0, seed=3)
    knocked = knocked_rig(rig, (1, 3), 3.0, 0.05, seed=0)
    for step in (3, 1):
        xy, score = tracks.xy[:, ::step], tracks.score[:, ::step]
        runs = []
        for solver in SOLVERS:
            t = time.process_time()
            runs.append((solver, refine_rig(knocked, xy, score, SelfCalConfig(solver=solver)).cameras,
                         time.process_time() - t))
        if anipose:
            got = anipose_refine(knocked, xy, score)
            if got is not None:
                runs.append(("aniposelib", *got))
        for solver, cams, seconds in runs:
            rot, mm, scale = rig_difference(rig, cams)
            lines.append(f"{xy.shape[1]:>6} {solver:<12} {rot.max():>7.3f} {mm.max():>7.2f} {scale:>7.4f} "
                         f"{seconds:>7.2f}")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-anipose", action="store_true", help="skip aniposelib")
    parser.add_argument("--no-synthetic", action="store_true", help="skip the synthetic rows")
    args = parser.parse_args()
    logging.basicConfig(level=logging.ERROR)
    anipose = not args.no_anipose
    qualisys = load_qualisys(data.qualisys_file())
    tracks = demo_tracks()
    print("\n".join(real_rows(qualisys.subset(tracks.camera_names), tracks, anipose)), end="\n\n")
    if not args.no_synthetic:
        print("\n".join(synthetic_rows(anipose)))


if __name__ == "__main__":
    main()

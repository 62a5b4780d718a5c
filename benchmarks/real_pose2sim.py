"""Real data: the Pose2Sim demo (4 cameras, 60 fps, 100 frames of a person balancing), baselines side by side.

    python benchmarks/real_pose2sim.py [--no-checkerboard]

Fetches and caches the pose2sim 0.10.49 and 0.4.15 wheels (see ``pose2sim_data.py``), then prints:

1. the Qualisys import against Pose2Sim's conversion of the same file;
2. the two readings of the Qualisys distortion against the demo's checkerboard images;
3. the 2D keypoints per camera (the shipped OpenPose BODY_25B JSON, and any cached detector output:
   ``~/.cache/mitori/bench/<detector>/camXX.npz``, plain NPZ, written by the detector benchmark);
4. sync offsets on the shipped JSON and with camera 2's first 7 frames removed (floors: |offset| <= 0.5 frame,
   7 +- 0.5);
5. the leave-one-camera-out error per camera and mean, frames 0-99 and 50-99, for plain unweighted DLT (the
   baseline), mitori's default triangulation and variants, per rig (the Qualisys file read both ways, and any
   ``~/.cache/mitori/bench/rigs/*.toml``, e.g. a rig refined on frames 0-49, measured on 50-99);
6. 3D quality: bone-length SD over the 8 limb segments, jitter, and distance to Pose2Sim's own TRC after a
   rigid alignment.

The person compared is the most confident one per camera and frame (triangulate.holdout explains why).
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

import numpy as np
import pose2sim_data as data

from base.joints import LIMB_JOINTS
from capture.cameras.group import CameraGroup, load_calibration, load_qualisys
from capture.keypoints import read_detections, tracks_from_detections
from capture.keypoints.tracks2d import Tracks2D
from triangulate.config import TriangulateConfig
from triangulate.holdout import bone_length_sd, configured, leave_one_camera_out, plain_dlt
from triangulate.offsets import apply_offsets
from triangulate.people import choose_people
from triangulate.reconstruct import triangulate_tracks
from triangulate.sync import sync_tracks

FPS = 60.0
METHODS = {
    "plain DLT (baseline)": None,
    "mitori default": TriangulateConfig(),
    "default, no smoothing": TriangulateConfig(smooth=False),
    "old default (10 px gate)": TriangulateConfig(gate="fixed", smooth=False, bone_lengths=False),
    "no robust gate": TriangulateConfig(robust=False, smooth=False),
    "smooth, no bone term": TriangulateConfig(smooth=True, bone_lengths=False),
    "no robust + smooth": TriangulateConfig(robust=False, smooth=True, bone_lengths=False),
    "no robust + smooth + bones": TriangulateConfig(robust=False, smooth=True),
}
RANGES = ((0, 100), (50, 100))


def method_of(conf):
    return plain_dlt() if conf is None else configured(conf)


# -- 1. Qualisys import ---------------------------------------------------------------------------------------
def qualisys_table() -> list[str]:
    ours = load_qualisys(data.demo_0415() / "calibration" / "Calib.qca.txt", distortion="pose2sim")
    theirs = load_calibration(data.demo_0415() / "calibration" / "Calib_qualisys.toml")
    start = time.perf_counter()
    raw = load_qualisys(data.qualisys_file())
    ms = 1000 * (time.perf_counter() - start)
    lines = [f"Qualisys import ({data.qualisys_file().name}, {ms:.1f} ms) vs Pose2Sim's TOML of the same file",
             f"{'camera':<8} {'fx px':>9} {'cx, cy px':>16} {'max |dK|':>9} {'max |dR|':>9} {'max |dt| m':>10} "
             f"{'k1 raw':>8} {'k1 /64':>9} {'max |d dist|':>12}"]
    for c, name in enumerate(raw.names):
        lines.append(f"{name:<8} {raw.K[c, 0, 0]:>9.2f} {raw.K[c, 0, 2]:>7.1f}, {raw.K[c, 1, 2]:>6.1f} "
                     f"{np.abs(ours.K[c] - theirs.K[c]).max():>9.1e} {np.abs(ours.R[c] - theirs.R[c]).max():>9.1e} "
                     f"{np.abs(ours.t[c] - theirs.t[c]).max():>10.1e} {raw.dist[c, 0]:>8.4f} "
                     f"{ours.dist[c, 0]:>9.6f} {np.abs(ours.dist[c] - theirs.dist[c]).max():>12.1e}")
    return lines


# -- 2. Distortion readings against the checkerboard images ----------------------------------------------------
def _corners(camera: str):
    """Plain OpenCV 4x7 inner corners (subpixel) of each checkerboard image of ``camera``."""
    import cv2

    found = []
    for path in data.checkerboard_images(camera):
        gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
        ok, xy = cv2.findChessboardCorners(gray, (4, 7), flags=flags)
        if ok:
            criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4)
            found.append(cv2.cornerSubPix(gray, xy.reshape(-1, 1, 2), (5, 5), (-1, -1), criteria).reshape(-1, 2))
    return found


def _board_rms(K, dist, views, board) -> float:
    """Reprojection RMS (px) of the corners with K and dist fixed, each view's pose free (IPPE + LM)."""
    import cv2

    sq = []
    for xy in views:
        _, rvec, tvec = cv2.solvePnP(board, xy, K, dist, flags=cv2.SOLVEPNP_IPPE)
        rvec, tvec = cv2.solvePnPRefineLM(board, xy, K, dist, rvec, tvec)
        proj = cv2.projectPoints(board, rvec, tvec, K, dist)[0].reshape(-1, 2)
        sq.append(np.sum((proj - xy) ** 2, axis=1))
    return float(np.sqrt(np.mean(np.concatenate(sq))))


def _fit_k1k2(K, views, board, size) -> tuple[float, float]:
    import cv2

    flags = (cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_FIX_FOCAL_LENGTH | cv2.CALIB_FIX_PRINCIPAL_POINT
             | cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST)
    _, _, dist, _, _ = cv2.calibrateCamera([board] * len(views), [v.astype(np.float32) for v in views], size,
                                           K.copy(), np.zeros(5), flags=flags)
    return float(dist.ravel()[0]), float(dist.ravel()[1])


def _shift(cams_a: CameraGroup, cams_b: CameraGroup, c: int, xy: np.ndarray) -> np.ndarray:
    """``(N,)`` displacement (px) between two distortion readings of camera ``c`` at the pixels ``xy (N, 2)``:
    the rays of reading a drawn with reading b."""
    return np.linalg.norm(cams_b.subset([c]).distort(cams_a.subset([c]).undistort(xy[None]))[0] - xy, axis=1)


def distortion_table(tracks: Tracks2D) -> list[str]:
    raw = load_qualisys(data.qualisys_file())
    divided = load_qualisys(data.qualisys_file(), distortion="pose2sim")
    board = np.zeros((28, 3), np.float32)
    board[:, :2] = np.mgrid[0:4, 0:7].T.reshape(-1, 2) * 0.06
    lines = ["Qualisys distortion: raw coefficients vs Pose2Sim's (divided by 64), on the checkerboard images "
             "(K fixed at Qualisys, each view's pose free)",
             f"{'camera':<8} {'views':>5} {'reach':>5} {'RMS raw px':>10} {'RMS /64 px':>10} {'fit k1':>8} "
             f"{'fit k2':>8} {'raw k1':>8} {'raw k2':>8} {'shift board px':>14} {'image corner':>12}"]
    for c, name in enumerate(raw.names):
        views = _corners(name)
        on_board = np.concatenate(views)
        w, h = raw.image_wh[c]
        reach = np.linalg.norm(on_board - raw.K[c, :2, 2], axis=1).max() / np.hypot(w / 2, h / 2)
        image_corners = np.array([[0, 0], [w - 1, 0], [0, h - 1], [w - 1, h - 1]], dtype=float)
        k1, k2 = _fit_k1k2(raw.K[c], views, board, (int(w), int(h)))
        rms_raw, rms_div = (_board_rms(raw.K[c], cams.dist[c], views, board) for cams in (raw, divided))
        lines.append(f"{name:<8} {len(views):>5} {reach:>5.2f} {rms_raw:>10.3f} {rms_div:>10.3f} {k1:>8.4f} {k2:>8.4f} "
                     f"{raw.dist[c, 0]:>8.4f} {raw.dist[c, 1]:>8.4f} "
                     f"{np.median(_shift(raw, divided, c, on_board)):>14.2f} "
                     f"{_shift(raw, divided, c, image_corners).max():>12.1f}")
    lines.append("  (reach: farthest board corner from the principal point / half the image diagonal; shift: how far "
                 "the two readings place the same ray, median over the board corners and worst image corner; fit: "
                 "OpenCV's k1, k2 with the Qualisys K fixed)")
    for label, cams in (("raw", raw), ("/64", divided)):
        loo = leave_one_camera_out(cams, tracks)
        lines.append(f"  leave-one-camera-out, plain DLT, {label:>3} reading: {_cells(loo.median_px)}  "
                     f"mean {loo.mean_px:.2f} px")
    return lines


# -- 3. 2D keypoints ------------------------------------------------------------------------------------------
def keypoint_sources() -> dict[str, dict[str, Path]]:
    sources = {"OpenPose JSON (shipped)": data.openpose_folders()}
    for detector in ("blazepose",):
        found = data.detector_npz(detector)
        if found:
            sources[f"{detector} (cached)"] = found
    return sources


def read_source(paths: dict[str, Path], cameras: CameraGroup):
    """Tracks with the most confident person per camera and frame, and the one mitori's reader would keep."""
    layout = "BODY_25B" if all(p.is_dir() for p in paths.values()) else None
    dets = [read_detections(p, layout=layout) for p in paths.values()]
    names = tuple(paths)
    confident = tracks_from_detections(dets, names, FPS)
    consistent = tracks_from_detections(dets, names, FPS, cameras.subset(names), choose_people)
    return dets, confident, consistent


def keypoint_table(label: str, dets, tracks: Tracks2D, consistent: Tracks2D) -> list[str]:
    limb = [tracks.joint_names.index(j) for j in LIMB_JOINTS]
    lines = [f"2D keypoints: {label}",
             f"{'camera':<8} {'frames':>6} {'max people':>10} {'found %':>8} {'limb score':>10} "
             f"{'score>=0.3 %':>12} {'other person %':>14}"]
    for c, name in enumerate(tracks.camera_names):
        s = tracks.score[c][:, limb]
        found = (s >= 0.3).any(1)
        same = (tracks.xy[c] == consistent.xy[c]) | np.isnan(tracks.xy[c]) & np.isnan(consistent.xy[c])
        differs = ~same.all((1, 2))
        lines.append(f"{name:<8} {tracks.n_frames:>6} {dets[c].xy.shape[1]:>10} {100 * found.mean():>8.1f} "
                     f"{s[s > 0].mean():>10.3f} {100 * (s >= 0.3).mean():>12.1f} {100 * differs.mean():>14.1f}")
    lines.append("  (other person %: frames where the person consistent across cameras, which mitori's reader "
                 "keeps, is not the most confident one)")
    return lines


# -- 4. Sync --------------------------------------------------------------------------------------------------
def _drop_first(tracks: Tracks2D, camera: int, n: int) -> Tracks2D:
    xy, score = np.full_like(tracks.xy, np.nan), np.zeros_like(tracks.score)
    xy[:], score[:] = tracks.xy, tracks.score
    xy[camera, :-n], xy[camera, -n:] = tracks.xy[camera, n:], np.nan
    score[camera, :-n], score[camera, -n:] = tracks.score[camera, n:], 0.0
    return Tracks2D(xy, score, tracks.joint_names, tracks.camera_names, tracks.fps)


def sync_table(label: str, cameras: CameraGroup, tracks: Tracks2D):
    lines = [f"Sync: {label} (reference {tracks.camera_names[0]}; offset in frames, +- one standard deviation)",
             f"{'case':<34} " + " ".join(f"{n:>15}" for n in tracks.camera_names) + f" {'seconds':>8} {'floor':>6}"]
    results = {}
    for case, tr, expect in (("as shipped", tracks, np.zeros(4)),
                             (f"{tracks.camera_names[1]}'s first 7 frames removed", _drop_first(tracks, 1, 7),
                              np.array([0, 7, 0, 0]))):
        start = time.perf_counter()
        result = sync_tracks(cameras, tr)
        seconds = time.perf_counter() - start
        got = np.array([c.offset_frames for c in result.cameras])
        ok = np.all(np.abs(got - expect) <= 0.5)
        cells = " ".join(f"{c.offset_frames:>+8.2f} +-{c.uncertainty_frames:4.2f}" + ("!" if c.ambiguous else " ")
                         for c in result.cameras)
        floor = ("ok" if ok else "MISS") if label.startswith("OpenPose") else "-"
        lines.append(f"{case:<34} {cells} {seconds:>8.1f} {floor:>6}")
        results[case] = result
    lines.append("  (! = flagged ambiguous)")
    return lines, results["as shipped"]


# -- 5. Leave-one-camera-out ----------------------------------------------------------------------------------
def _cells(values) -> str:
    return " ".join(f"{v:>7.2f}" for v in values)


def _reprojected(cams: CameraGroup, tracks: Tracks2D, xyz: np.ndarray, span) -> np.ndarray:
    """Median distance per camera between the 12 limb detections (score >= 0.3) and ``xyz`` reprojected."""
    idx = [tracks.joint_names.index(j) for j in LIMB_JOINTS]
    xy, ok = tracks.xy[:, span[0]:span[1]][:, :, idx], tracks.score[:, span[0]:span[1]][:, :, idx] >= 0.3
    err = np.linalg.norm(cams.subset(tracks.camera_names).project(xyz[span[0]:span[1]]) - xy, axis=-1)
    return np.array([np.median(e[o & np.isfinite(e)]) for e, o in zip(err, ok)])


def reference_rows(cams: CameraGroup, tracks: Tracks2D, span) -> list[tuple[str, np.ndarray]]:
    """In-sample references (each camera helped make the points it is compared with): Pose2Sim's own TRC and
    the plain DLT of all four cameras, reprojected. No triangulation from the other cameras can be expected to
    beat these in a left-out camera; they show how much of the held-out error is the calibration's."""
    trc = data.pose2sim_trc()
    ref = _limbs(trc.xyz, trc.joint_names)
    sub = Tracks2D(tracks.xy, tracks.score, tracks.joint_names, tracks.camera_names, tracks.fps)
    all4 = plain_dlt()(cams.subset(tracks.camera_names), sub)
    limbs = all4[:, [tracks.joint_names.index(j) for j in LIMB_JOINTS]]
    return [("Pose2Sim TRC, in-sample", _reprojected(cams, tracks, ref, span)),
            ("all-4 plain DLT, in-sample", _reprojected(cams, tracks, limbs, span))]


def holdout_table(label: str, rigs: dict[str, tuple[CameraGroup, tuple]], tracks: Tracks2D,
                  synced: Tracks2D | None) -> list[str]:
    names = tracks.camera_names
    lines = [f"Leave-one-camera-out error (px, median per left-out camera; score >= 0.3): {label}",
             f"{'rig':<26} {'method':<26} {'frames':>7} " + " ".join(f"{n:>7}" for n in names)
             + f" {'mean':>7} {'x base':>7}"]
    for rig_label, (cams, ranges) in rigs.items():
        for span in ranges:
            base = None
            for method_label, conf in METHODS.items():
                loo = leave_one_camera_out(cams, tracks, method_of(conf), frames=span)
                base = base or loo.mean_px
                lines.append(f"{rig_label:<26} {method_label:<26} {span[0]:>3}-{span[1] - 1:<3} "
                             f"{_cells(loo.median_px)} {loo.mean_px:>7.2f} {loo.mean_px / base:>7.3f}")
            if rig_label.startswith("Qualisys (raw"):
                for ref_label, med in reference_rows(cams, tracks, span):
                    lines.append(f"{rig_label:<26} {ref_label:<26} {span[0]:>3}-{span[1] - 1:<3} {_cells(med)} "
                                 f"{med.mean():>7.2f} {med.mean() / base:>7.3f}")
            if synced is not None and rig_label.startswith("Qualisys (raw"):
                loo = leave_one_camera_out(cams, synced, plain_dlt(), frames=span)
                lines.append(f"{rig_label:<26} {'plain DLT, synced':<26} {span[0]:>3}-{span[1] - 1:<3} "
                             f"{_cells(loo.median_px)} {loo.mean_px:>7.2f} {loo.mean_px / base:>7.3f}")
    return lines


# -- 6. 3D quality --------------------------------------------------------------------------------------------
def _jitter_mm(xyz: np.ndarray) -> float:
    return float(np.nanmean(np.linalg.norm(np.diff(xyz, 2, axis=0), axis=-1)) * 1000)


def _limbs(xyz, joint_names) -> np.ndarray:
    return xyz[:, [list(joint_names).index(j) for j in LIMB_JOINTS]]


def quality_table(label: str, cameras: CameraGroup, tracks: Tracks2D) -> list[str]:
    trc = data.pose2sim_trc()
    ref = _limbs(trc.xyz, trc.joint_names)
    lines = [f"3D quality, frames 0-99, 12 limb joints: {label}",
             f"{'method':<26} {'recon %':>8} {'dropped %':>9} {'bone SD cm':>10} {'jitter mm/f2':>12} "
             f"{'to P2S mm':>9} {'aligned':>8} {'x base':>7}"]
    base = None
    for method_label, conf in METHODS.items():
        dropped = ""
        if conf is None:
            xyz = plain_dlt()(cameras.subset(tracks.camera_names), tracks)
        else:
            motion, quality = triangulate_tracks(cameras, tracks, conf=conf)
            xyz, dropped = motion.xyz, f"{100 * quality['summary']['observations_dropped_fraction']:.1f}"
        limbs = _limbs(xyz, tracks.joint_names)
        aligned = data.rigid_align(limbs.reshape(-1, 3), ref.reshape(-1, 3))
        dist = float(np.nanmedian(np.linalg.norm(aligned - ref.reshape(-1, 3), axis=-1)) * 1000)
        as_is = float(np.nanmedian(np.linalg.norm(limbs - ref, axis=-1)) * 1000)
        base = base or dist
        sd = np.nanmean(list(bone_length_sd(limbs, LIMB_JOINTS).values())) * 100
        lines.append(f"{method_label:<26} {100 * np.isfinite(limbs).all(-1).mean():>8.1f} {dropped:>9} {sd:>10.2f} "
                     f"{_jitter_mm(limbs):>12.2f} {as_is:>9.1f} {dist:>8.1f} {dist / base:>7.3f}")
    sd = np.nanmean(list(bone_length_sd(ref, LIMB_JOINTS).values())) * 100
    lines.append(f"{'Pose2Sim TRC (its own)':<26} {100 * np.isfinite(ref).all(-1).mean():>8.1f} {'':>9} {sd:>10.2f} "
                 f"{_jitter_mm(ref):>12.2f}")
    lines.append("  (to P2S: median distance to Pose2Sim's TRC as both are, in the Qualisys world; aligned: after a "
                 "rigid fit that leaves out the 2.5 x median outliers; x base: of the aligned distance)")
    return lines


def extra_rigs() -> dict[str, tuple[CameraGroup, tuple]]:
    """Rigs others write for comparison (e.g. refined on frames 0-49): measured on frames 50-99 only."""
    folder = data.BENCH_CACHE / "rigs"
    return {f"{p.stem} (cached)": (load_calibration(p), (RANGES[1],)) for p in sorted(folder.glob("*.toml"))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-checkerboard", action="store_true", help="skip the checkerboard images (slow)")
    args = parser.parse_args()
    logging.basicConfig(level=logging.ERROR)
    raw = load_qualisys(data.qualisys_file())
    rigs = {"Qualisys (raw distortion)": (raw, RANGES),
            "Qualisys (/64, Pose2Sim)": (load_qualisys(data.qualisys_file(), distortion="pose2sim"), RANGES)}
    rigs.update(extra_rigs())
    print("\n".join(qualisys_table()), end="\n\n")
    for label, paths in keypoint_sources().items():
        dets, tracks, consistent = read_source(paths, raw)
        print("\n".join(keypoint_table(label, dets, tracks, consistent)), end="\n\n")
        if label.startswith("OpenPose") and not args.no_checkerboard:
            print("\n".join(distortion_table(tracks)), end="\n\n")
        lines, offsets = sync_table(label, raw, consistent)
        print("\n".join(lines), end="\n\n")
        synced = apply_offsets(tracks, offsets)
        print("\n".join(holdout_table(label, rigs, tracks, synced)), end="\n\n")
        print("\n".join(quality_table(label, raw, tracks)), end="\n\n")


if __name__ == "__main__":
    main()

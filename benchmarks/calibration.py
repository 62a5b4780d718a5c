"""Calibration accuracy and speed: rig bundle adjustment (two solvers) against chained pairwise poses.

Run: ``python benchmarks/calibration.py [--views 300] [--skip-scipy] [--demo]``. Scenes: a ring of 4 and of 8
cameras (3 m radius, 1920 x 1080, f ~1400 px, distorted), a 10 x 7 ChArUco board (0.1 m squares) waved
through 300 poses, corners projected with 0.5 px Gaussian noise, true intrinsics. Errors are the worst camera,
in camera 0's frame (the declared world frame, no other alignment). The checkerboard rows use the same poses
with a 9 x 6 inner-corner checkerboard of the same squares (odd x even: a physical corner order), a view
counting only where a camera sees every corner. ``--demo`` also times the demo's path:
rendering 1920 x 1080 images of 6 cameras, detecting, calibrating intrinsics and the rig from them.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from capture.calibration.boards import BoardDetection, CharucoBoard, Checkerboard
from capture.calibration.bundle_adjust import Intrinsics, bundle_adjust
from capture.calibration.camera_errors import camera_errors, compare_cameras
from capture.calibration.config import CalibrateConfig
from capture.calibration.rig import calibrate_rig
from mitori.synthetic.board_views import board_detections, render_charuco_views, rig_board_poses
from mitori.synthetic.camera_rigs import ring_rig

BOARD = CharucoBoard(10, 7, 0.1, 0.075)
CHECKER = Checkerboard(9, 6, 0.1)  # the same 10 x 7 squares as a checkerboard: 9 x 6 inner corners, order unique


def _row(label, cams, truth, seconds, base=None):
    err = camera_errors(cams, truth, frame="first_camera")
    row = {"method": label, "rot": err.rotation_deg.max(), "centre": err.center_mm.max(),
           "scale": 100 * abs(err.scale - 1), "time": seconds}
    if base:
        row["ratio"] = f"{base['rot'] / row['rot']:.1f}x / {base['centre'] / row['centre']:.1f}x"
    return row


def rig_case(n_cameras: int, n_views: int, scipy: bool) -> list[dict]:
    truth = ring_rig(n_cameras, radius_m=3.0, seed=1)
    poses = rig_board_poses(truth, BOARD, n_views, seed=3, radius_m=0.9)
    detections = board_detections(truth, BOARD, poses, 0.5, seed=4)
    start = time.perf_counter()
    result = calibrate_rig(detections, BOARD, truth)
    total = time.perf_counter() - start
    obs = result.observations
    views = np.flatnonzero(np.isfinite(result.world_from_board[:, 0, 0]))
    compact = np.searchsorted(views, obs.view)
    obs = type(obs)(obs.camera, compact, obs.corner, obs.xy)
    lens = Intrinsics(np.array(truth.K), np.array(truth.dist), False)
    # re-run each solver alone from the chained start, for its own time
    boards0 = result.world_from_board[views]  # (the adjusted boards; the solver's time is dominated by its iterations)
    rows = [_row(f"{n_cameras} cams: chained pairwise (no BA)", result.initial, truth, float("nan"))]
    for solver in (["schur", "scipy"] if scipy else ["schur"]):
        t0 = time.perf_counter()
        conf = CalibrateConfig(ba_solver=solver, max_iterations=100 if solver == "schur" else 1000)
        adjusted = bundle_adjust(lens, result.initial.cam_from_world, boards0, BOARD.corners, obs, conf)
        seconds = time.perf_counter() - t0
        cams = type(truth)(truth.names, truth.K, truth.dist, adjusted.cam_from_world, truth.image_wh)
        rows.append(_row(f"{n_cameras} cams: BA {solver}", cams, truth, seconds, rows[0]))
    rows.append(_row(f"{n_cameras} cams: calibrate_rig (PnP+graph+2xBA)", result.cameras, truth, total, rows[0]))
    rows[-1]["note"] = f"{len(result.observations)} corners, {len(views)} views"
    return rows


def checker_case(n_cameras: int, n_views: int) -> list[dict]:
    """The same scene with the checkerboard: a view counts only when a camera sees every corner."""
    truth = ring_rig(n_cameras, radius_m=3.0, seed=1)
    poses = rig_board_poses(truth, CHECKER, n_views, seed=3, radius_m=0.9)
    detections = {name: [d if len(d) == CHECKER.n_corners else BoardDetection.failed(d.image_wh, "partial")
                         for d in dets] for name, dets in board_detections(truth, CHECKER, poses, 0.5, seed=4).items()}
    start = time.perf_counter()
    result = calibrate_rig(detections, CHECKER, truth)
    total = time.perf_counter() - start
    views = int(np.isfinite(result.world_from_board[:, 0, 0]).sum())
    rows = [_row(f"{n_cameras} cams: checkerboard, chained (no BA)", result.initial, truth, float("nan"))]
    rows.append(_row(f"{n_cameras} cams: checkerboard, calibrate_rig", result.cameras, truth, total, rows[0]))
    rows[-1]["note"] = f"{len(result.observations)} corners, {views} views"
    return rows


def demo_case(n_views: int = 60) -> dict:
    truth = ring_rig(6, seed=0)
    board = CharucoBoard(10, 7, 0.15, 0.1125)
    start = time.perf_counter()
    views = render_charuco_views(truth, board, n_views, seed=0, blur=0.8, noise=2.0, floor_view=True)
    result = calibrate_rig(views.images, board, config=CalibrateConfig(floor_view=0))
    numbers = compare_cameras(result.cameras, truth, result.rms_px)
    numbers["seconds"] = round(time.perf_counter() - start, 2)
    return numbers


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--views", type=int, default=300)
    parser.add_argument("--skip-scipy", action="store_true")
    parser.add_argument("--demo", action="store_true")
    args = parser.parse_args()
    rows = rig_case(4, args.views, not args.skip_scipy) + rig_case(8, args.views, not args.skip_scipy)
    rows += checker_case(4, args.views) + checker_case(8, args.views)
    print(f"{'method':<46} {'rot max (deg)':>13} {'centre max (mm)':>15} {'scale err (%)':>13} {'time (s)':>9}"
          f"  vs chained (rot / centre)")
    for r in rows:
        print(f"{r['method']:<46} {r['rot']:>13.4f} {r['centre']:>15.3f} {r['scale']:>13.4f} {r['time']:>9.2f}"
              f"  {r.get('ratio', '')} {r.get('note', '')}")
    if args.demo:
        print("demo path (6 x 1920x1080, 60 views rendered, detected, intrinsics + rig, floor frame):", demo_case())


if __name__ == "__main__":
    main()

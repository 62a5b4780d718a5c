"""Intrinsics from the Pose2Sim demo's checkerboard JPGs against the Qualisys calibration, beside plain OpenCV.

Run: ``python benchmarks/real_intrinsics.py`` (downloads the pose2sim 0.10.49 wheel once, see
``pose2sim_data.py``). Per camera (7 views of 1088 x 1920, a 4 x 7 inner-corner board, 60 mm squares):

- ``mitori``: :func:`capture.calibration.intrinsics.calibrate_intrinsics` as ``mitori calibrate intrinsics`` runs
  it (validated detections, outlier views confirmed against the others' fit, the fit checks);
- ``mitori fixpp``: the same with ``calibrate.fix_principal_point = true`` (principal point at the image centre);
- ``OpenCV SB``: ``findChessboardCornersSB(EXHAUSTIVE)`` on every image, then ``calibrateCamera`` on every
  grid found, nothing validated or rejected (what mitori did before);
- ``OpenCV classic``: ``findChessboardCorners`` + ``cornerSubPix`` (11 x 11), then ``calibrateCamera``.

The reference is the Qualisys calibration (``capture.cameras.load_calibration`` of ``Calib.qca.txt``); its
principal point is itself uncertain (every demo view is in the central half of the image height). A row for
cam01's 6-view subset (views 01, 03-07; it diverged to fx = 196 800 px before) closes the table, also with
view 05 replaced by the wrong grid OpenCV once returned for it (``6+shirt``: mitori's fit vs plain
``calibrateCamera`` on the same corners). Times are CPU
seconds of the whole camera (detection and fit).
"""

from __future__ import annotations

import logging
import sys
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
import pose2sim_data as data  # noqa: E402

from capture.calibration.boards import Checkerboard  # noqa: E402
from capture.calibration.config import CalibrateConfig  # noqa: E402
from capture.calibration.intrinsics import calibrate_intrinsics, detect_views  # noqa: E402
from capture.cameras.group import load_calibration  # noqa: E402

BOARD = Checkerboard(4, 7, 0.06)
CONF = CalibrateConfig(board="checkerboard", squares_x=5, squares_y=8, square_m=0.06)
SUBSET = (0, 2, 3, 4, 5, 6)


def _opencv(images: list[Path], classic: bool) -> dict:
    start = time.process_time()
    obj, img, wh = [], [], None
    for path in images:
        gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        wh = gray.shape[::-1]
        if classic:
            found, xy = cv2.findChessboardCorners(gray, (4, 7), flags=cv2.CALIB_CB_ADAPTIVE_THRESH
                                                  | cv2.CALIB_CB_NORMALIZE_IMAGE)
            if found:
                xy = cv2.cornerSubPix(gray, xy, (11, 11), (-1, -1),
                                      (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4))
        else:
            found, xy = cv2.findChessboardCornersSB(gray, (4, 7), flags=cv2.CALIB_CB_EXHAUSTIVE)
        if found:
            obj.append(BOARD.corners.astype(np.float32))
            img.append(xy.reshape(-1, 2).astype(np.float32))
    if len(obj) < 3:
        return {"views": f"{len(obj)}/{len(images)}", "K": np.full((3, 3), np.nan), "rms": np.nan,
                "seconds": time.process_time() - start, "notes": []}
    rms, K, _, _, _ = cv2.calibrateCamera(obj, img, wh, None, None)
    return {"views": f"{len(obj)}/{len(images)}", "K": K, "rms": rms, "seconds": time.process_time() - start,
            "notes": [f"{len(images) - len(obj)} views without a grid"] if len(obj) < len(images) else []}


def _shirt_grid():
    """The wrong grid ``findChessboardCornersSB`` once returned for cam01_05 (corners on the shirt; vendored)."""
    from capture.calibration.board_detections import load_detections

    return load_detections(Path(__file__).parents[1] / "tests/data/pose2sim_checkerboard/cam01_05_bad_grid.npz")[0]


def _plain_fit(detections) -> dict:
    """``calibrateCamera`` on the given corners, nothing validated or rejected."""
    start = time.process_time()
    rms, K, _, _, _ = cv2.calibrateCamera([BOARD.corners.astype(np.float32)] * len(detections),
                                          [d.xy.astype(np.float32) for d in detections], (1088, 1920), None, None)
    return {"views": f"{len(detections)}/{len(detections)}", "K": K, "rms": rms,
            "seconds": time.process_time() - start, "notes": []}


def _mitori(detections, labels, conf, seconds_detect: float) -> dict:
    start = time.process_time()
    result = calibrate_intrinsics(detections, BOARD, conf)
    names = [Path(label).name for label in labels]
    notes = [f"{names[v]}: {why}" for v, why in sorted(result.rejected.items())]
    if not result:
        notes.append(f"FAILED: {result.reason}")
    notes += [f"warning: {w.split(';')[0]}" for w in result.warnings]
    return {"views": f"{int(result.used.sum())}/{len(detections)}", "K": result.K, "rms": result.rms_px,
            "seconds": seconds_detect + time.process_time() - start, "notes": notes}


def _line(camera: str, method: str, row: dict, K_ref: np.ndarray) -> str:
    K = row["K"]
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    dfx, dfy = 100 * (fx / K_ref[0, 0] - 1), 100 * (fy / K_ref[1, 1] - 1)
    return (f"{camera:<10} {method:<15} {row['views']:>5} {fx:>8.1f} {fy:>8.1f} {cx:>7.1f} {cy:>7.1f} "
            f"{dfx:>+7.2f} {dfy:>+7.2f} {cx - K_ref[0, 2]:>+7.1f} {cy - K_ref[1, 2]:>+7.1f} {row['rms']:>7.3f} "
            f"{row['seconds']:>6.1f}")


def main() -> None:
    logging.basicConfig(level=logging.ERROR)
    qualisys = load_calibration(data.qualisys_file())
    header = (f"{'camera':<10} {'method':<15} {'views':>5} {'fx':>8} {'fy':>8} {'cx':>7} {'cy':>7} {'dfx %':>7} "
              f"{'dfy %':>7} {'dcx px':>7} {'dcy px':>7} {'RMS px':>7} {'CPU s':>6}")
    lines, notes = [header], []
    fixpp = CONF.model_copy(update={"fix_principal_point": True})
    for c, camera in enumerate(data.CAMERAS):
        K_ref = qualisys.K[qualisys.names.index(camera)] if camera in qualisys.names else qualisys.K[c]
        images = data.checkerboard_images(camera)
        start = time.process_time()
        detections, labels = detect_views(images, BOARD)
        seconds = time.process_time() - start
        lines.append(f"{'Qualisys':<10} {camera:<15} {'':>5} {K_ref[0, 0]:>8.1f} {K_ref[1, 1]:>8.1f} "
                     f"{K_ref[0, 2]:>7.1f} {K_ref[1, 2]:>7.1f}")
        rows = {"mitori": _mitori(detections, labels, CONF, seconds),
                "mitori fixpp": _mitori(detections, labels, fixpp, seconds),
                "OpenCV SB": _opencv(images, classic=False), "OpenCV classic": _opencv(images, classic=True)}
        if camera == "cam01":
            subset = [images[i] for i in SUBSET]
            rows["mitori 6 views"] = _mitori([detections[i] for i in SUBSET], [labels[i] for i in SUBSET], CONF, 0)
            rows["OpenCV SB 6"] = _opencv(subset, classic=False)
            shirt = [detections[i] if i != 4 else _shirt_grid() for i in SUBSET]
            rows["mitori 6+shirt"] = _mitori(shirt, [labels[i] for i in SUBSET], CONF, 0)
            rows["OpenCV 6+shirt"] = _plain_fit(shirt)
        for method, row in rows.items():
            lines.append(_line(camera, method, row, K_ref))
            notes += [f"  {camera} {method}: {n}" for n in row["notes"]]
    print("Intrinsics from the demo's checkerboard JPGs vs Qualisys (d = estimate - Qualisys)")
    print("\n".join(lines))
    print("views not used, failures and warnings:")
    print("\n".join(notes) if notes else "  none")


if __name__ == "__main__":
    main()

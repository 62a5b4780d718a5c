"""Single-camera intrinsics from board images: ``calibrate_intrinsics`` -> ``IntrinsicsResult``.

Models: OpenCV pinhole with 5 coefficients ``(k1, k2, p1, p2, k3)`` (``cv2.calibrateCamera``) or OpenCV fisheye
``(k1..k4)`` (``cv2.fisheye.calibrate``; its flags are taken by name, since their values changed between
OpenCV 4 and 5, and ``CALIB_RECOMPUTE_EXTRINSIC`` is needed for it to converge). Views with too few corners
are rejected before the fit, views whose reprojection RMS is an outlier after it (then the fit is redone).
A fit that cannot be made (too few usable views, OpenCV refusing the data) is a falsy result with a reason.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import cv2
import numpy as np

from base.errors import InputError
from capture.calibration.boards import Board, BoardDetection
from capture.calibration.config import CalibrateConfig
from capture.calibration.images import check_same_size, iter_images
from capture.cameras.group import CameraGroup
from capture.cameras.projection import project_camera_points

log = logging.getLogger(__name__)

_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 200, 1e-12)
COVERAGE_GRID = 10  # coverage = share of the cells of a 10 x 10 grid over the image holding a used corner


@dataclass(frozen=True, eq=False)
class IntrinsicsResult:
    """One camera's calibrated intrinsics; falsy (with ``reason``) when no fit could be made.

    Attributes:
        K: ``(3, 3)`` intrinsic matrix, pixels (NaN when failed).
        dist: ``(5,)`` pinhole or ``(4,)`` fisheye coefficients.
        fisheye: the lens model.
        image_wh: ``(2,)`` image width and height, pixels.
        rms_px: reprojection RMS over the used views' corners, pixels.
        view_rms_px: ``(V,)`` per-view reprojection RMS, NaN for views not used.
        used: ``(V,)`` which views the fit used.
        rejected: ``{view index: reason}`` for every view not used.
        cam_from_board: ``(V, 3, 4)`` board pose of each used view, metres (NaN otherwise).
        coverage: share of the image (10 x 10 grid cells) holding a used corner, 0..1.
        detections: the ``V`` board detections, in input order.
        labels: ``(V,)`` where each view came from (file name, ``video#frame``, ``array[i]``).
        warnings: what makes the result weakly determined (poor coverage, parallel boards).
        reason: why the fit failed ("" when it succeeded).
    """

    K: np.ndarray
    dist: np.ndarray
    fisheye: bool
    image_wh: tuple[int, int]
    rms_px: float
    view_rms_px: np.ndarray
    used: np.ndarray
    rejected: dict
    cam_from_board: np.ndarray
    coverage: float
    detections: tuple[BoardDetection, ...]
    labels: tuple[str, ...]
    warnings: tuple[str, ...] = ()
    reason: str = ""

    def __bool__(self) -> bool:
        return not self.reason

    def camera(self, name: str = "cam_0") -> CameraGroup:
        """These intrinsics as a one-camera group at the world origin."""
        return CameraGroup((name,), self.K[None], self.dist[None], np.eye(3, 4)[None],
                           np.asarray(self.image_wh, float)[None], self.fisheye)


def detect_views(images, board: Board, every_n_frames: int | None = None) -> tuple[list[BoardDetection], list[str]]:
    """Detect ``board`` in every image; returns the detections and the views' labels, in order.

    Args:
        images: image paths, ``(H, W[, 3])`` arrays, a video path (sampled every ``every_n`` frames), or
            :class:`BoardDetection` objects (passed through).
        board: the board.
        every_n_frames: video sampling step, frames (None: the ``[calibrate]`` default).

    Raises:
        FileNotFoundError, InputError: an unreadable file (see :mod:`capture.calibration.images`); images of
            different sizes; no images at all.
    """
    every_n = CalibrateConfig.default("every_n_frames") if every_n_frames is None else every_n_frames
    if isinstance(images, (list, tuple)) and images and all(isinstance(d, BoardDetection) for d in images):
        detections, labels = list(images), [f"view[{i}]" for i in range(len(images))]
    else:
        detections, labels = [], []
        for label, image in iter_images(images, every_n):
            detections.append(board.detect(image))
            labels.append(label)
    if not detections:
        raise InputError("no images given")
    check_same_size(zip(labels, (d.image_wh for d in detections)))
    log.info("board found in %d of %d views", sum(map(bool, detections)), len(detections))
    return detections, labels


def project_board(K: np.ndarray, dist: np.ndarray, fisheye: bool, cam_from_board: np.ndarray,
                  points: np.ndarray) -> np.ndarray:
    """``(N, 3)`` board points seen at ``cam_from_board (3, 4)`` -> ``(N, 2)`` distorted pixels."""
    return project_camera_points(points @ cam_from_board[:, :3].T + cam_from_board[:, 3], K, dist, fisheye)


def _fit(obj: list, img: list, wh, fisheye: bool):
    """OpenCV's calibration on the given views -> ``(K, dist, (V, 3, 4) poses)``, or a reason string."""
    try:
        if fisheye:
            flags = cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW
            _, K, dist, rvecs, tvecs = cv2.fisheye.calibrate(
                [o[:, None] for o in obj], [i[:, None] for i in img], wh, np.eye(3), np.zeros(4), flags=flags,
                criteria=_CRITERIA)
        else:
            _, K, dist, rvecs, tvecs = cv2.calibrateCamera(
                [o.astype(np.float32) for o in obj], [i.astype(np.float32) for i in img], wh, None, None,
                criteria=_CRITERIA)
    except cv2.error as exc:  # OpenCV rejects ill-conditioned data this way: a failed fit, not a crash
        return f"OpenCV could not calibrate: {str(exc).strip().splitlines()[-1]}"
    poses = np.array([np.hstack([cv2.Rodrigues(r)[0], np.reshape(t, (3, 1))]) for r, t in zip(rvecs, tvecs)])
    return np.asarray(K, float), np.asarray(dist, float).reshape(-1), poses


def _failed(detections, labels, fisheye, wh, rejected, reason) -> IntrinsicsResult:
    v = len(detections)
    log.info("intrinsics calibration failed: %s", reason)
    return IntrinsicsResult(np.full((3, 3), np.nan), np.full(4 if fisheye else 5, np.nan), fisheye, wh, np.nan,
                            np.full(v, np.nan), np.zeros(v, bool), rejected, np.full((v, 3, 4), np.nan), 0.0,
                            tuple(detections), tuple(labels), (), reason)


def calibrate_intrinsics(images, board: Board, conf: CalibrateConfig | None = None, *, min_views: int = 3
                         ) -> IntrinsicsResult:
    """Calibrate one camera's intrinsics from images (or detections) of ``board``.

    Args:
        images: image paths, ``(H, W[, 3])`` arrays, a video path sampled every ``conf.every_n_frames`` frames,
            or :class:`BoardDetection` objects.
        board: the board.
        conf: the ``[calibrate]`` table (None: its defaults). ``fisheye`` fits the OpenCV fisheye model (4
            coefficients) instead of the 5-coefficient pinhole one; views with fewer than ``min_corners`` detected
            corners are rejected; a view whose RMS exceeds both ``view_outlier_factor`` times the median view RMS
            and ``max_view_rms_px`` is rejected and the fit redone; a warning is logged when the used corners
            cover less of the image than ``min_coverage`` (0..1), or when every board normal lies within
            ``parallel_deg`` of their mean (parallel boards: focal length and distance are confounded).
        min_views: fewest usable views for a fit.

    Returns:
        :class:`IntrinsicsResult`, falsy with a reason when too few views are usable or the fit fails.

    Raises:
        FileNotFoundError, InputError: unreadable or differently sized images (see :func:`detect_views`).
    """
    conf = CalibrateConfig() if conf is None else conf
    fisheye, min_corners = conf.fisheye, conf.min_corners
    detections, labels = detect_views(images, board, conf.every_n_frames)
    wh = detections[0].image_wh
    rejected = {}
    for v, det in enumerate(detections):
        if not det:
            rejected[v] = det.reason or "board not found"
        elif len(det) < min_corners:
            rejected[v] = f"too few corners ({len(det)} < {min_corners})"
    while True:
        used = [v for v in range(len(detections)) if v not in rejected]
        if len(used) < min_views:
            return _failed(detections, labels, fisheye, wh, rejected,
                           f"only {len(used)} usable views of {len(detections)}, need {min_views}")
        obj = [board.corners[detections[v].ids] for v in used]
        img = [detections[v].xy for v in used]
        fit = _fit(obj, img, wh, fisheye)
        if isinstance(fit, str):
            return _failed(detections, labels, fisheye, wh, rejected, fit)
        K, dist, poses = fit
        errors = np.array([_rms(project_board(K, dist, fisheye, p, o) - i) for p, o, i in zip(poses, obj, img)])
        limit = max(conf.view_outlier_factor * np.median(errors), conf.max_view_rms_px)
        outliers = [v for v, e in zip(used, errors) if e > limit]
        if not outliers:
            break
        for v, e in zip(used, errors):
            if e > limit:
                rejected[v] = f"outlier view (RMS {e:.2f} px > {limit:.2f} px)"
    return _result(detections, labels, fisheye, wh, rejected, used, K, dist, poses, errors, conf.min_coverage,
                   conf.parallel_deg)


def _rms(residuals: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(residuals ** 2, axis=-1))))


def _result(detections, labels, fisheye, wh, rejected, used, K, dist, poses, errors, min_coverage, parallel_deg):
    v = len(detections)
    view_rms, all_poses, mask = np.full(v, np.nan), np.full((v, 3, 4), np.nan), np.zeros(v, bool)
    view_rms[used], all_poses[used], mask[used] = errors, poses, True
    counts = np.array([len(detections[u]) for u in used])
    rms = float(np.sqrt(np.sum(errors ** 2 * counts) / counts.sum()))
    xy = np.concatenate([detections[u].xy for u in used])
    coverage = corner_coverage(xy, wh)
    warnings = []
    if coverage < min_coverage:
        warnings.append(f"corners cover only {100 * coverage:.0f}% of the image: the principal point and "
                        "distortion are weakly determined; move the board to the image edges")
    spread = _normal_spread_deg(poses)
    if spread < parallel_deg:
        warnings.append(f"every board view is within {spread:.1f} deg of the same orientation (fronto-parallel): "
                        "focal length and distance are confounded; tilt the board")
    for w in warnings:
        log.warning(w)
    log.info("intrinsics: RMS %.3f px over %d views, coverage %.0f%%", rms, len(used), 100 * coverage)
    for arr in (view_rms, all_poses, mask):
        arr.setflags(write=False)
    return IntrinsicsResult(K, dist, fisheye, wh, rms, view_rms, mask, rejected, all_poses, coverage,
                            tuple(detections), tuple(labels), tuple(warnings))


def corner_coverage(xy: np.ndarray, image_wh) -> float:
    """Share of the cells of a ``COVERAGE_GRID`` square grid over the image that hold a corner of ``xy (N, 2)``."""
    if len(xy) == 0:
        return 0.0
    cells = np.floor(np.asarray(xy) / np.asarray(image_wh, float) * COVERAGE_GRID).astype(int)
    cells = np.clip(cells, 0, COVERAGE_GRID - 1)
    return len({(a, b) for a, b in cells}) / COVERAGE_GRID ** 2


def _normal_spread_deg(poses: np.ndarray) -> float:
    """Largest angle between a board normal (in the camera frame) and the mean normal, degrees."""
    normals = poses[:, :, 2]
    mean = normals.mean(axis=0)
    mean /= np.linalg.norm(mean)
    return float(np.degrees(np.arccos(np.clip(normals @ mean, -1, 1))).max())


def intrinsics_group(results: dict[str, IntrinsicsResult]) -> CameraGroup:
    """Several cameras' intrinsics as one group (identity poses), in the dict's order.

    Raises:
        InputError: a failed result (naming the camera and the reason) or mixed lens models.
    """
    bad = [f"{name} ({r.reason})" for name, r in results.items() if not r]
    if bad:
        raise InputError(f"intrinsics calibration failed for camera {', '.join(bad)}")
    if len({r.fisheye for r in results.values()}) > 1:
        raise InputError("cannot mix fisheye and pinhole cameras in one rig")
    rs = list(results.values())
    return CameraGroup(tuple(results), np.stack([r.K for r in rs]), np.stack([r.dist for r in rs]),
                       np.tile(np.eye(3, 4), (len(rs), 1, 1)), np.array([r.image_wh for r in rs], float),
                       rs[0].fisheye)

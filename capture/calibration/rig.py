"""Rig extrinsics from synchronised views of a moving board: ``calibrate_rig`` -> ``RigResult``.

The board is a ChArUco board, or a checkerboard whose corner order is physically unique (odd x even inner
corners, e.g. 4 x 7: see :mod:`capture.calibration.checkerboard_grid`), so that every camera names a corner alike.
A checkerboard is seen whole or not at all; the steps are the same.

1. Detect the board in every camera's views (view ``v`` of every camera is the same instant).
2. Intrinsics per camera (given, or calibrated from the same views).
3. Per (camera, view) board pose ``cam_from_board`` by planar PnP (IPPE) on undistorted corners.
4. A camera graph weighted by shared views; its maximum spanning tree from camera 0 chains relative poses
   ``cam2_from_cam1``, each a robust average over the shared views (rotation medoid, inliers averaged).
5. Bundle adjustment of all cameras and board poses (:mod:`capture.calibration.bundle_adjust`), robust loss; corners
   reprojecting beyond ``outlier_px`` are dropped and the adjustment redone.
6. World frame: camera 0, or a board view declared as the floor (origin at the board's origin, x along the
   board's x, z up out of the printed face: ``world_from_board = [diag(1, -1, -1) | 0]`` for that view).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from base.errors import InputError
from base.poses import compose, invert
from capture.calibration.boards import Board, BoardDetection, CharucoBoard
from capture.calibration.bundle_adjust import Intrinsics, Observations, bundle_adjust
from capture.calibration.config import CalibrateConfig
from capture.calibration.intrinsics import calibrate_intrinsics, corner_coverage, detect_views, intrinsics_group
from capture.cameras.group import CameraGroup

log = logging.getLogger(__name__)

FLOOR_FROM_BOARD = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True, eq=False)
class CameraReport:
    """One camera's share of the rig calibration: RMS (px), views and corners used, image coverage (0..1)."""

    name: str
    rms_px: float
    views_used: int
    corners_used: int
    coverage: float


@dataclass(frozen=True, eq=False)
class RigResult:
    """A calibrated rig.

    Attributes:
        cameras: the adjusted cameras, in the world frame (camera 0 or the floor board).
        initial: the cameras before bundle adjustment (chained pairwise poses), same world frame.
        world_from_board: ``(V, 3, 4)`` adjusted board poses, metres; NaN for views not used.
        rms_px: reprojection RMS over the inlier corners, pixels.
        per_camera: a :class:`CameraReport` per camera.
        observations: the inlier corners the final adjustment used.
        residuals: ``(M, 2)`` their reprojection errors, pixels.
        outliers: corners dropped by the outlier test.
        intrinsics: the per-camera intrinsics calibrated here (empty when intrinsics were given).
        warnings: what makes the result weakly determined.
    """

    cameras: CameraGroup
    initial: CameraGroup
    world_from_board: np.ndarray
    rms_px: float
    per_camera: tuple[CameraReport, ...]
    observations: Observations
    residuals: np.ndarray
    outliers: int
    intrinsics: dict = field(default_factory=dict)
    warnings: tuple[str, ...] = ()

    def save(self, path) -> None:
        """Write the cameras as an Anipose/Pose2Sim TOML (atomically), with the RMS in its metadata."""
        self.cameras.save(path, {"adjusted": True, "error": round(self.rms_px, 6)})


def _detect_all(views: Mapping, board, every_n: int) -> dict[str, list[BoardDetection]]:
    if not isinstance(views, Mapping) or not views:
        raise InputError("views: expected a mapping of camera name -> images, got nothing")
    from tqdm import tqdm

    detections = {str(name): detect_views(images, board, every_n)[0]
                  for name, images in tqdm(views.items(), desc="detecting boards", unit="camera", disable=None,
                                           leave=False)}
    counts = {name: len(d) for name, d in detections.items()}
    if len(set(counts.values())) > 1:
        raise InputError(f"cameras must have the same number of synchronised views, got {counts}")
    return detections


def _check_seen(detections: dict[str, list[BoardDetection]], min_corners: int) -> None:
    never = [name for name, dets in detections.items() if not any(d and len(d) >= min_corners for d in dets)]
    if never:
        n = len(next(iter(detections.values())))
        raise InputError(f"camera {', '.join(never)} never saw the board (0 of {n} views with at least "
                         f"{min_corners} corners); remove it or record views it can see")


def _intrinsics(detections, board, given, conf: CalibrateConfig) -> tuple[CameraGroup, dict]:
    names = list(detections)
    if isinstance(given, CameraGroup):
        missing = [n for n in names if n not in given.names]
        if missing:
            raise InputError(f"intrinsics given for {list(given.names)} but not for camera {', '.join(missing)}")
        return given.subset(names), {}
    results = dict(given or {})
    for name in names:
        if name not in results:
            results[name] = calibrate_intrinsics(detections[name], board, conf, camera=name)
    computed = {n: r for n, r in results.items() if given is None or n not in given}
    return intrinsics_group({n: results[n] for n in names}), computed


def board_poses(cams: CameraGroup, detections: dict[str, list[BoardDetection]], board, min_corners: int,
                max_rms_px: float) -> np.ndarray:
    """``(C, V, 3, 4)`` ``cam_from_board`` of every usable detection by planar PnP; NaN elsewhere."""
    n_view = len(next(iter(detections.values())))
    poses = np.full((len(cams), n_view, 3, 4), np.nan)
    for c, name in enumerate(cams.names):
        f = cams.K[c, 0, 0]
        for v, det in enumerate(detections[name]):
            if not det or len(det) < min_corners:
                continue
            norm = cams.subset([c]).undistort(det.xy[None])[0]
            obj = board.corners[det.ids]
            n, rvecs, tvecs, errors = cv2.solvePnPGeneric(obj, norm, np.eye(3), None, flags=cv2.SOLVEPNP_IPPE)
            if n == 0:
                continue
            best = int(np.argmin(np.ravel(errors)))
            pose = np.hstack([cv2.Rodrigues(rvecs[best])[0], tvecs[best].reshape(3, 1)])
            cam = obj @ pose[:, :3].T + pose[:, 3]
            median_px = f * float(np.median(np.linalg.norm(cam[:, :2] / cam[:, 2:] - norm, axis=1)))
            if median_px > 3 * max_rms_px:  # a median: single bad corners are left to the adjustment's outlier test
                log.debug("%s view %d: board pose median error %.2f px, not used", name, v, median_px)
                continue
            poses[c, v] = pose
    return poses


def average_poses(poses: np.ndarray) -> np.ndarray:
    """Robust mean of ``(n, 3, 4)`` estimates of one pose: rotation medoid, then the mean of its inliers."""
    rot = Rotation.from_matrix(poses[:, :, :3])
    q = rot.as_quat()
    angles = 2 * np.arccos(np.clip(np.abs(q @ q.T), 0, 1))
    medoid = int(np.argmin(angles.sum(axis=1)))
    spread = angles[medoid]
    inliers = spread <= max(3 * np.median(spread), np.deg2rad(0.5))
    t = poses[inliers, :, 3]
    t_dev = np.linalg.norm(t - np.median(t, axis=0), axis=1)
    keep = t_dev <= max(3 * np.median(t_dev), 1e-3)
    R = rot[np.flatnonzero(inliers)[keep]].mean().as_matrix()
    return np.hstack([R, t[keep].mean(axis=0)[:, None]])


def _spanning_tree(seen: np.ndarray, names) -> list[tuple[int, int]]:
    """Edges ``(parent, child)`` of the maximum spanning tree of shared views from camera 0 (Prim).

    Raises:
        InputError: cameras that share no views with the part of the rig connected to camera 0.
    """
    shared = seen.astype(int) @ seen.T.astype(int)
    np.fill_diagonal(shared, 0)
    inside, edges = {0}, []
    while len(inside) < len(names):
        best = max(((shared[p, c], p, c) for p in inside for c in range(len(names)) if c not in inside))
        if best[0] == 0:
            out = [names[c] for c in range(len(names)) if c not in inside]
            connected = ", ".join(names[c] for c in sorted(inside))
            raise InputError(f"camera {', '.join(out)} share no board views with {connected}: "
                             "record views that both groups see at once")
        inside.add(best[2])
        edges.append((best[1], best[2]))
    return edges


def chain_poses(cam_from_board: np.ndarray, names) -> np.ndarray:
    """``(C, 3, 4)`` initial ``cam_from_world`` (world = camera 0) chained along the spanning tree."""
    seen = np.isfinite(cam_from_board[:, :, 0, 0])
    cams = np.empty((len(names), 3, 4))
    cams[0] = np.eye(3, 4)
    for p, c in _spanning_tree(seen, names):
        both = seen[p] & seen[c]
        c_from_p = compose(cam_from_board[c, both], invert(cam_from_board[p, both]))
        cams[c] = compose(average_poses(c_from_p), cams[p])
        log.debug("%s from %s over %d shared views", names[c], names[p], int(both.sum()))
    return cams


def _initial_boards(cam_from_board, cams, detections, names) -> np.ndarray:
    """``(V, 3, 4)`` ``world_from_board`` from the camera seeing the most corners of each view; NaN if unseen."""
    n_view = cam_from_board.shape[1]
    boards = np.full((n_view, 3, 4), np.nan)
    for v in range(n_view):
        seen = [c for c in range(len(names)) if np.isfinite(cam_from_board[c, v, 0, 0])]
        if seen:
            best = max(seen, key=lambda c: len(detections[names[c]][v]))
            boards[v] = compose(invert(cams[best]), cam_from_board[best, v])
    return boards


def _observations(cam_from_board, detections, names, views) -> Observations:
    """The corners of every posed detection in ``views``; ``view`` counts positions in ``views``."""
    cams, vs, ids, xy = [], [], [], []
    for c, name in enumerate(names):
        for k, v in enumerate(views):
            if np.isfinite(cam_from_board[c, v, 0, 0]):
                det = detections[name][v]
                cams.append(np.full(len(det), c))
                vs.append(np.full(len(det), k))
                ids.append(det.ids)
                xy.append(det.xy)
    return Observations(np.concatenate(cams), np.concatenate(vs), np.concatenate(ids), np.concatenate(xy))


def _world_frame(cams, boards, floor_view):
    """Re-express poses in the floor frame of ``floor_view`` (or leave camera 0 as the world)."""
    if floor_view is None:
        return cams, boards
    new_from_old = compose(np.hstack([FLOOR_FROM_BOARD, np.zeros((3, 1))]), invert(boards[floor_view]))
    return compose(cams, invert(new_from_old)), compose(new_from_old, boards)


def _adjust(intr: CameraGroup, cams0, boards0, board, obs, conf: CalibrateConfig):
    """Two passes: robust adjustment, drop corners beyond ``outlier_px``, adjust again."""
    lens = Intrinsics(np.array(intr.K), np.array(intr.dist), intr.fisheye)
    first = bundle_adjust(lens, cams0, boards0, board.corners, obs, conf)
    inlier = np.linalg.norm(first.residuals, axis=1) <= conf.outlier_px
    log.info("%d of %d corners beyond %.1f px dropped", int((~inlier).sum()), len(obs), conf.outlier_px)
    second = bundle_adjust(first.intrinsics, first.cam_from_world, first.world_from_board, board.corners,
                           obs.select(inlier), conf)
    return second, obs.select(inlier), int((~inlier).sum())


def calibrate_rig(views: Mapping, board: Board, intrinsics=None, config: CalibrateConfig | None = None,
                  ) -> RigResult:
    """Calibrate a rig's extrinsics (and optionally intrinsics) from synchronised views of a board.

    Args:
        views: camera name -> that camera's ``V`` views (image paths, arrays, a video path, or
            :class:`BoardDetection` objects); view ``v`` of every camera is the same instant.
        board: a ChArUco board, or a :class:`Checkerboard` with odd x even inner corners (refused otherwise,
            before any detection: its corner order would be ambiguous between cameras).
        intrinsics: a :class:`CameraGroup` holding every camera's K and dist (poses ignored), a mapping
            name -> :class:`IntrinsicsResult`, or None to calibrate each camera from its own views.
        config: the ``[calibrate]`` settings (defaults when None).

    Returns:
        :class:`RigResult`.

    Raises:
        InputError: an ambiguous checkerboard, unreadable or mismatched inputs, a camera that never saw the
            board, cameras sharing no views with the rest, a failed intrinsics fit, or a floor view that no camera saw.
    """
    conf = config or CalibrateConfig()
    if not (isinstance(board, CharucoBoard) or getattr(board, "unambiguous", False)):
        raise InputError(f"rig calibration needs a ChArUco board or a checkerboard with odd x even inner corners: "
                         f"the corner order of {board.cols}x{board.rows} inner corners is ambiguous between cameras")
    detections = _detect_all(views, board, conf.every_n_frames)
    names = list(detections)
    _check_seen(detections, conf.min_corners)
    intr, computed = _intrinsics(detections, board, intrinsics, conf)
    cam_from_board = board_poses(intr, detections, board, conf.min_corners, conf.max_view_rms_px)
    _check_seen({n: [d if np.isfinite(cam_from_board[c, v, 0, 0]) else BoardDetection.failed(d.image_wh, "pose")
                     for v, d in enumerate(detections[n])] for c, n in enumerate(names)}, conf.min_corners)
    cams0 = chain_poses(cam_from_board, names)
    boards0 = _initial_boards(cam_from_board, cams0, detections, names)
    n_seen = np.isfinite(cam_from_board[:, :, 0, 0]).sum(axis=0)
    floor = conf.floor_view
    if floor is not None and (floor >= len(n_seen) or n_seen[floor] == 0):
        raise InputError(f"floor_view {floor}: the board was not found in that view by any camera "
                         f"({len(n_seen)} views)")
    views_used = [v for v in range(len(n_seen)) if n_seen[v] >= 2 or v == floor]
    obs = _observations(cam_from_board, detections, names, views_used)  # views numbered 0.. in views_used
    adjusted, inliers, n_out = _adjust(intr, cams0, boards0[views_used], board, obs, conf)
    compact_floor = None if floor is None else views_used.index(floor)
    cams, used_boards = _world_frame(adjusted.cam_from_world, adjusted.world_from_board, compact_floor)
    init_cams, _ = _world_frame(cams0, boards0[views_used], compact_floor)
    boards = np.full((len(n_seen), 3, 4), np.nan)
    boards[views_used] = used_boards
    inliers = Observations(inliers.camera, np.asarray(views_used)[inliers.view], inliers.corner, inliers.xy)
    lens = adjusted.intrinsics
    group = CameraGroup(tuple(names), lens.K, lens.dist, cams, intr.image_wh, intr.fisheye)
    initial = CameraGroup(tuple(names), intr.K, intr.dist, init_cams, intr.image_wh, intr.fisheye)
    reports = _reports(names, inliers, adjusted.residuals, intr.image_wh)
    warnings = tuple(w for r in computed.values() for w in r.warnings)
    rms = float(np.sqrt(np.mean(np.sum(adjusted.residuals ** 2, axis=1))))
    log.info("rig: %d cameras, %d views, RMS %.3f px", len(names), len(views_used), rms)
    return RigResult(group, initial, boards, rms, reports, inliers, adjusted.residuals, n_out, computed, warnings)


def _reports(names, obs: Observations, residuals, image_wh) -> tuple[CameraReport, ...]:
    out = []
    for c, name in enumerate(names):
        mine = obs.camera == c
        err = residuals[mine]
        rms = float(np.sqrt(np.mean(np.sum(err ** 2, axis=1)))) if len(err) else float("nan")
        out.append(CameraReport(name, rms, int(len(np.unique(obs.view[mine]))), int(mine.sum()),
                                corner_coverage(obs.xy[mine], image_wh[c])))
    return tuple(out)

"""Single-camera intrinsics from board images: ``calibrate_intrinsics`` -> ``IntrinsicsResult``.

Models: OpenCV pinhole with 5 coefficients ``(k1, k2, p1, p2, k3)`` (``cv2.calibrateCamera``) or OpenCV fisheye
``(k1..k4)`` (``cv2.fisheye.calibrate``; its flags are taken by name, since their values changed between
OpenCV 4 and 5, and ``CALIB_RECOMPUTE_EXTRINSIC`` is needed for it to converge). Views with too few corners
are rejected before the fit, a view whose reprojection RMS is an outlier after it, confirmed against the other
views' fit (then the fit is redone). A fit that cannot be made (too few usable views, OpenCV refusing the data)
or that does not pass the checks of :mod:`capture.calibration.fit_checks` (RMS, plausible focal length and its
standard deviation, a monotonic distortion) is a falsy result with a reason.
"""

from __future__ import annotations

import collections
import logging
import re
from dataclasses import dataclass, field

import cv2
import numpy as np

from base.errors import InputError
from capture.calibration.boards import Board, BoardDetection
from capture.calibration.config import CalibrateConfig
from capture.calibration.fit_checks import fit_failure, fit_warnings, named_std
from capture.calibration.images import check_same_size, iter_images
from capture.cameras.group import CameraGroup
from capture.cameras.projection import project_camera_points

log = logging.getLogger(__name__)

_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 200, 1e-12)
_MAX_RESCUE_VIEWS = 40  # a diverged fit is searched for its one wrong view (one refit per view) up to this many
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
        std: OpenCV's standard deviations of the intrinsics by name (``fx``, ``fy``, ``cx``, ``cy``, ``k1``, ...),
            pixels or unitless; empty for fisheye fits and failed ones.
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
    std: dict = field(default_factory=dict)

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


def _fit(obj: list, img: list, wh, fisheye: bool, fix_principal_point: bool):
    """OpenCV's calibration on the given views -> ``(K, dist, (V, 3, 4) poses, std)``, or a reason string.

    ``std`` names OpenCV's standard deviations of the pinhole intrinsics (empty for fisheye, which reports none).
    With ``fix_principal_point`` the principal point stays at the image centre, ``((w - 1) / 2, (h - 1) / 2)``.
    """
    w, h = wh
    K0 = np.array([[max(wh), 0, (w - 1) / 2], [0, max(wh), (h - 1) / 2], [0, 0, 1]])
    std = None
    try:
        if fisheye:
            flags = cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW
            if fix_principal_point:
                flags |= cv2.fisheye.CALIB_USE_INTRINSIC_GUESS | cv2.fisheye.CALIB_FIX_PRINCIPAL_POINT
            _, K, dist, rvecs, tvecs = cv2.fisheye.calibrate(
                [o[:, None] for o in obj], [i[:, None] for i in img], wh, K0 if fix_principal_point else np.eye(3),
                np.zeros(4), flags=flags, criteria=_CRITERIA)
        else:
            flags = cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_FIX_PRINCIPAL_POINT if fix_principal_point else 0
            _, K, dist, rvecs, tvecs, std, _, _ = cv2.calibrateCameraExtended(
                [o.astype(np.float32) for o in obj], [i.astype(np.float32) for i in img], wh,
                K0 if fix_principal_point else None, None, flags=flags, criteria=_CRITERIA)
    except cv2.error as exc:  # OpenCV rejects ill-conditioned data this way: a failed fit, not a crash
        return f"OpenCV could not calibrate: {str(exc).strip().splitlines()[-1]}"
    poses = np.array([np.hstack([cv2.Rodrigues(r)[0], np.reshape(t, (3, 1))]) for r, t in zip(rvecs, tvecs)])
    return np.asarray(K, float), np.asarray(dist, float).reshape(-1), poses, named_std(std)


def _view_rms_alone(K, dist, fisheye, obj, img) -> float:
    """RMS (px) of one view with the intrinsics fixed and its board pose fitted alone (IPPE, then LM)."""
    camera = CameraGroup(("c",), K[None], dist[None], np.eye(3, 4)[None], np.ones((1, 2)), fisheye)
    norm = camera.undistort(img[None])[0]
    ok, rvec, tvec = cv2.solvePnP(obj, norm, np.eye(3), None, flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        return float("inf")
    rvec, tvec = cv2.solvePnPRefineLM(obj, norm, np.eye(3), None, rvec, tvec)
    pose = np.hstack([cv2.Rodrigues(rvec)[0], tvec.reshape(3, 1)])
    return _rms(project_board(K, dist, fisheye, pose, obj) - img)


def _reason_kind(why: str) -> str:
    """A rejection reason without its numbers and details, to count views by kind."""
    kind = re.sub(r"\s*\(.*?\)", "", why)
    return "too few corners" if kind.startswith("only ") else re.sub(r"\b\d+\b", "N", kind)


def log_rejected(rejected: dict, labels, camera: str = "") -> None:
    """The views not used and why, after ``camera:`` if given: one warning line per reason (up to 5 views
    named); with more than two reasons, one warning line counting the views of each kind, and the per-reason
    lines at INFO (``-v``; every view's reason is in the calibration report)."""
    prefix = f"{camera}: " if camera else ""
    by_reason: dict[str, list[str]] = {}
    for v, why in sorted(rejected.items()):
        by_reason.setdefault(why, []).append(labels[v])
    level = logging.WARNING
    if len(by_reason) > 2:
        kinds = collections.Counter()
        for why, views in by_reason.items():
            kinds[_reason_kind(why)] += len(views)
        log.warning("%s%d of %d views not used: %s (each view's reason: -v, or the calibration report)", prefix,
                    len(rejected), len(labels), ", ".join(f"{n} {kind}" for kind, n in kinds.most_common()))
        level = logging.INFO
    for why, views in by_reason.items():
        more = f" and {len(views) - 5} more" if len(views) > 5 else ""
        log.log(level, "%sview%s %s%s not used: %s", prefix, "s" if len(views) > 1 else "", ", ".join(views[:5]),
                more, why)


def _failed(detections, labels, fisheye, wh, rejected, reason, warnings=(), logged=None, camera: str = ""
            ) -> IntrinsicsResult:
    """A failed result; ``rejected`` views are logged here, ``logged`` ones (already logged) only kept."""
    v = len(detections)
    log_rejected(rejected, labels, camera)
    rejected = {**(logged or {}), **rejected}
    log.info("intrinsics calibration failed: %s", reason)
    return IntrinsicsResult(np.full((3, 3), np.nan), np.full(4 if fisheye else 5, np.nan), fisheye, wh, np.nan,
                            np.full(v, np.nan), np.zeros(v, bool), rejected, np.full((v, 3, 4), np.nan), 0.0,
                            tuple(detections), tuple(labels), tuple(warnings), reason)


def calibrate_intrinsics(images, board: Board, conf: CalibrateConfig | None = None, *, min_views: int = 3,
                         camera: str = "") -> IntrinsicsResult:
    """Calibrate one camera's intrinsics from images (or detections) of ``board``.

    Args:
        images: image paths, ``(H, W[, 3])`` arrays, a video path sampled every ``conf.every_n_frames`` frames,
            or :class:`BoardDetection` objects.
        board: the board.
        conf: the ``[calibrate]`` table (None: its defaults). ``fisheye`` fits the OpenCV fisheye model (4
            coefficients) instead of the 5-coefficient pinhole one; views with fewer than ``min_corners`` detected
            corners are rejected; when the worst view's RMS exceeds both ``view_outlier_factor`` times the median
            view RMS and ``max_view_rms_px``, the fit is redone without it, and it is rejected only if it still
            misses by that much with the other views' intrinsics (else every view is kept); the final fit is
            checked (``max_rms_px``, ``min_focal_ratio``/``max_focal_ratio``, ``max_focal_std_rel``, distortion
            monotonic over the image: :mod:`capture.calibration.fit_checks`) and is a failed result when it
            does not pass; ``fix_principal_point`` keeps the principal point at the image centre. Warnings are
            logged (and kept in ``warnings``) when the principal point is poorly constrained (``min_span``,
            ``max_principal_std_px``), the used corners cover less of the image than ``min_coverage`` (0..1),
            or every board normal lies within ``parallel_deg`` of their mean (focal length and distance are
            confounded). Every view not used is logged with its reason.
        min_views: fewest usable views for a fit.
        camera: the camera's name, written before every line logged (a rig calibrates several).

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
    fit = None
    while True:
        used = [v for v in range(len(detections)) if v not in rejected]
        if len(used) < min_views:
            return _failed(detections, labels, fisheye, wh, rejected,
                           f"only {len(used)} usable views of {len(detections)}, need {min_views}", camera=camera)
        if fit is None:
            fit = _fit(*_views(board, detections, used), wh, fisheye, conf.fix_principal_point)
            if isinstance(fit, str):
                return _failed(detections, labels, fisheye, wh, rejected, fit, camera=camera)
        K, dist, poses, std = fit
        obj, img = _views(board, detections, used)
        errors = np.array([_rms(project_board(K, dist, fisheye, p, o) - i) for p, o, i in zip(poses, obj, img)])
        if len(used) <= min_views:
            break
        worst = int(np.argmax(errors))
        if errors[worst] > _outlier_limit(errors, conf):
            suspect = used[worst]
        elif _pooled_rms(errors, detections, used) > conf.max_rms_px and len(used) <= _MAX_RESCUE_VIEWS:
            suspect = _most_harmful(board, detections, used, wh, fisheye, conf)  # a diverged fit: every view bad
        else:
            break
        verdict = None if suspect is None else _confirm_outlier(board, detections, used, suspect, wh, fisheye, conf)
        if verdict is None:  # the view fits the other views' intrinsics: it is not the outlier, keep every view
            break
        rejected[suspect], fit = verdict
    log_rejected(rejected, labels, camera)
    xy = np.concatenate([detections[u].xy for u in used])
    warnings = _warnings(K, xy, wh, poses, std, conf, camera)
    reason = fit_failure(K, dist, fisheye, wh, _pooled_rms(errors, detections, used), std, conf)
    if reason:
        return _failed(detections, labels, fisheye, wh, {}, reason, warnings, rejected, camera)
    return _result(detections, labels, fisheye, wh, rejected, used, K, dist, poses, errors, std, warnings)


def _views(board, detections, used) -> tuple[list, list]:
    return [board.corners[detections[v].ids] for v in used], [detections[v].xy for v in used]


def _outlier_limit(errors: np.ndarray, conf: CalibrateConfig) -> float:
    return max(conf.view_outlier_factor * float(np.median(errors)), conf.max_view_rms_px)


def _confirm_outlier(board, detections, used, v, wh, fisheye, conf):
    """Refit without view ``v``; ``(reason, fit)`` when ``v`` still does not fit those intrinsics, else None.

    A wrong view drags the joint fit so that good views look bad too (the demo: two good views at "43.5 px"
    while the views calibrate together at 0.27 px); judging the worst view against the others' fit keeps good
    views and rejects the one that is wrong.
    """
    others = [u for u in used if u != v]
    fit = _fit(*_views(board, detections, others), wh, fisheye, conf.fix_principal_point)
    if isinstance(fit, str):
        return None
    K, dist, poses, _ = fit
    obj, img = _views(board, detections, others)
    limit = _outlier_limit(np.array([_rms(project_board(K, dist, fisheye, p, o) - i)
                                     for p, o, i in zip(poses, obj, img)]), conf)
    alone = _view_rms_alone(K, dist, fisheye, board.corners[detections[v].ids], detections[v].xy)
    if alone <= limit:
        return None
    return f"outlier view (RMS {alone:.2f} px with the other views' intrinsics > {limit:.2f} px)", fit


def _most_harmful(board, detections, used, wh, fisheye, conf) -> int | None:
    """The view without which the others fit best (lowest RMS), or None when no fit without one passes.

    One wrong view can make a fit diverge so that every view misses by as much (the demo's shirt grid among six
    views: RMS 29 px in every view, fx 18 000 px); the median rule then sees no outlier.
    """
    best, best_rms = None, conf.max_rms_px
    for v in used:
        others = [u for u in used if u != v]
        fit = _fit(*_views(board, detections, others), wh, fisheye, conf.fix_principal_point)
        if isinstance(fit, str):
            continue
        K, dist, poses, _ = fit
        obj, img = _views(board, detections, others)
        errors = np.array([_rms(project_board(K, dist, fisheye, p, o) - i) for p, o, i in zip(poses, obj, img)])
        rms = _pooled_rms(errors, detections, others)
        if rms < best_rms:
            best, best_rms = v, rms
    return best


def _pooled_rms(errors: np.ndarray, detections, used) -> float:
    counts = np.array([len(detections[u]) for u in used])
    return float(np.sqrt(np.sum(errors ** 2 * counts) / counts.sum()))


def _rms(residuals: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(residuals ** 2, axis=-1))))


def _warnings(K, xy, wh, poses, std, conf: CalibrateConfig, camera: str = "") -> tuple[str, ...]:
    """What leaves the fit weakly determined (principal point, coverage, parallel boards); each one logged."""
    warnings = fit_warnings(K, xy, wh, std, conf)
    coverage = corner_coverage(xy, wh)
    if coverage < conf.min_coverage:
        warnings.append(f"corners cover only {100 * coverage:.0f}% of the image: the principal point and "
                        "distortion are weakly determined; move the board to the image edges")
    spread = _normal_spread_deg(poses)
    if spread < conf.parallel_deg:
        warnings.append(f"every board view is within {spread:.1f} deg of the same orientation (fronto-parallel): "
                        "focal length and distance are confounded; tilt the board")
    for w in warnings:
        log.warning("%s%s", f"{camera}: " if camera else "", w)
    return tuple(warnings)


def _result(detections, labels, fisheye, wh, rejected, used, K, dist, poses, errors, std, warnings):
    v = len(detections)
    view_rms, all_poses, mask = np.full(v, np.nan), np.full((v, 3, 4), np.nan), np.zeros(v, bool)
    view_rms[used], all_poses[used], mask[used] = errors, poses, True
    rms = _pooled_rms(errors, detections, used)
    coverage = corner_coverage(np.concatenate([detections[u].xy for u in used]), wh)
    log.info("intrinsics: RMS %.3f px over %d views, coverage %.0f%%", rms, len(used), 100 * coverage)
    for arr in (view_rms, all_poses, mask):
        arr.setflags(write=False)
    return IntrinsicsResult(K, dist, fisheye, wh, rms, view_rms, mask, rejected, all_poses, coverage,
                            tuple(detections), tuple(labels), warnings, "", std)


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

"""Refine a rig from the subject: bundle adjustment of the cameras' poses over the subject's own 2D joints.

A lab calibration drifts (a bumped tripod); the person in front of the cameras is a calibration object of its
own. Every (frame, joint) seen by 2+ cameras is a free 3D point; the cameras' ``cam_from_world`` (and, with
``refine_focal``, one focal-length factor per camera) are adjusted to minimise the confidence-weighted pixel
reprojection error under a robust loss. Intrinsics (principal point, distortion) stay fixed.

Gauge. Joints fix the rig only up to a similarity (7 degrees of freedom). The problem is solved with that
freedom open, then the result is mapped back into the input's world by the similarity that best keeps the
input: its rotation is the chordal mean of the cameras' rotation changes, its scale and translation those that
best keep the camera centres (least squares). So the mean camera centre, the mean orientation and the spread of
the camera centres (the metric scale) of the input are kept, and a change is shared among all cameras: a single
bumped camera moves back, and the others move by a little.

Two solvers: :func:`scipy.optimize.least_squares` with a sparse Jacobian (the default) and pycolmap's bundle
adjuster (:mod:`triangulate.selfcal_colmap`); ``benchmarks/real_refine.py`` compares them.

Shapes follow the house: ``xy (C, F, J, 2)`` pixels (OpenCV convention), ``score (C, F, J)``.
"""

from __future__ import annotations

import logging
import time
import warnings
from dataclasses import dataclass

import numpy as np

from base.errors import InputError, ShapeError
from base.poses import centers, compose, from_rotvec, rotation_angle_deg
from capture.cameras.group import CameraGroup
from capture.cameras.projection import to_pixels
from triangulate.config import PLAIN_DLT, SelfCalConfig
from triangulate.points import triangulate

log = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class Observations:
    """The bundle adjustment's data: M observations of P free points by C cameras.

    Attributes:
        camera: ``(M,)`` camera index of each observation.
        point: ``(M,)`` point index of each observation.
        xy: ``(M, 2)`` observed pixels.
        weight: ``(M,)`` confidence weights (the residual is multiplied by ``sqrt(weight)``).
        xyz: ``(P, 3)`` initial points, metres (plain DLT with the input rig).
        frame_joint: ``(P, 2)`` the frame and joint of each point.
    """

    camera: np.ndarray
    point: np.ndarray
    xy: np.ndarray
    weight: np.ndarray
    xyz: np.ndarray
    frame_joint: np.ndarray


@dataclass(frozen=True, eq=False)
class SelfCalResult:
    """A refined rig and what changed.

    Attributes:
        ok: False when the refinement failed (``message`` says why; ``cameras`` is then the input).
        message: one line for the console.
        cameras: the refined rig, in the input's world and scale.
        before_px, after_px: ``(C,)`` median reprojection error of the observations used, per camera, pixels.
        rotation_change_deg: ``(C,)`` angle between each camera's input and refined rotation.
        centre_change_mm: ``(C,)`` distance between each camera's input and refined centre.
        focal_change: ``(C,)`` refined / input focal length (geometric mean of fx and fy; 1 without
            ``refine_focal``).
        n_observations, n_points: the problem's size.
        seconds: wall time of the solve.
    """

    ok: bool
    message: str
    cameras: CameraGroup
    before_px: np.ndarray
    after_px: np.ndarray
    rotation_change_deg: np.ndarray
    centre_change_mm: np.ndarray
    focal_change: np.ndarray
    n_observations: int
    n_points: int
    seconds: float

    def table(self) -> str:
        """The per-camera change and error as a text table."""
        return change_table(self.cameras.names, self.rotation_change_deg, self.centre_change_mm, self.focal_change,
                            self.before_px, self.after_px)


def change_table(names, rotation_deg, centre_mm, focal, before_px, after_px) -> str:
    """Per camera (``(C,)`` each): rotation change (degrees), centre change (mm), focal factor, median error
    before and after (px), as a text table."""
    rows = [f"{'camera':<10} {'rotation deg':>12} {'centre mm':>10} {'focal x':>8} {'before px':>10} "
            f"{'after px':>9}"]
    for c, name in enumerate(names):
        rows.append(f"{name:<10} {rotation_deg[c]:>12.3f} {centre_mm[c]:>10.1f} {focal[c]:>8.4f} "
                    f"{before_px[c]:>10.2f} {after_px[c]:>9.2f}")
    return "\n".join(rows)


def _check_inputs(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray | None):
    xy = np.asarray(xy, dtype=float)
    if xy.ndim != 4 or xy.shape[0] != len(cameras) or xy.shape[-1] != 2:
        raise ShapeError("xy", f"({len(cameras)}, F, J, 2)", xy.shape)
    score = np.ones(xy.shape[:-1]) if score is None else np.asarray(score, dtype=float)
    if score.shape != xy.shape[:-1]:
        raise ShapeError("score", str(xy.shape[:-1]), score.shape)
    return xy, np.where(np.isfinite(score), score, 0.0)


def gather(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray | None, conf: SelfCalConfig) -> Observations:
    """The observations a refinement uses, checked for degeneracy.

    Observations with score >= ``conf.score_gate`` count; a (frame, joint) seen so by 2+ cameras becomes a point,
    initialised by the plain DLT with ``cameras``.

    Raises:
        ShapeError: ``xy``/``score`` do not match the cameras.
        InputError: too few frames, too little motion, or a camera with too few observations (says which).
    """
    xy, score = _check_inputs(cameras, xy, score)
    use = np.isfinite(xy).all(-1) & (score >= conf.score_gate) & (score > 0)
    seen = use.sum(0) >= 2
    xyz0 = triangulate(cameras, np.where(use[..., None], xy, np.nan), use.astype(float), PLAIN_DLT)
    seen &= np.isfinite(xyz0).all(-1)
    frames = int(seen.any(1).sum())
    if frames < conf.min_frames:
        raise InputError(f"too few frames to refine the rig: {frames} frames have a joint seen by 2+ cameras with "
                         f"score >= {conf.score_gate}, at least {conf.min_frames} are needed")
    motion = _motion_m(np.where(seen[..., None], xyz0, np.nan))
    if not motion >= conf.min_motion_m:
        raise InputError(f"too little motion to refine the rig: the joints move {1000 * motion:.1f} mm (median RMS "
                         f"about their mean), at least {conf.min_motion_mm:g} mm are needed; use a longer stretch "
                         "where the subject moves")
    f_idx, j_idx = np.nonzero(seen)
    pid = np.full(seen.shape, -1)
    pid[f_idx, j_idx] = np.arange(f_idx.size)
    used = use & seen[None]
    c_idx, of, oj = np.nonzero(used)
    counts = np.bincount(c_idx, minlength=len(cameras))
    few = [f"{cameras.names[c]} ({counts[c]})" for c in range(len(cameras)) if counts[c] < conf.min_observations]
    if few:
        raise InputError(f"too few observations shared with other cameras to refine the rig: {', '.join(few)}; at "
                         f"least {conf.min_observations} per camera are needed")
    return Observations(c_idx, pid[of, oj], xy[c_idx, of, oj], score[c_idx, of, oj], xyz0[f_idx, j_idx],
                        np.stack([f_idx, j_idx], 1))


def _motion_m(xyz: np.ndarray) -> float:
    """Median over joints of the RMS distance of a joint from its mean position, metres (NaN frames skipped)."""
    with warnings.catch_warnings():                                 # an all-NaN joint: "mean of empty slice"
        warnings.simplefilter("ignore", RuntimeWarning)
        dev = np.sqrt(np.nanmean(np.sum((xyz - np.nanmean(xyz, 0)) ** 2, -1), 0))
    dev = dev[np.isfinite(dev)]
    return float(np.median(dev)) if dev.size else 0.0


def project_observations(cameras: CameraGroup, obs: Observations, cam_from_world: np.ndarray, focal: np.ndarray,
                         xyz: np.ndarray) -> np.ndarray:
    """``(M, 2)`` projections of the observations' points with poses ``(C, 3, 4)`` and focal factors ``(C, 2)``
    (fx, fy)."""
    out = np.empty((len(obs.camera), 2))
    for c in range(len(cameras)):               # per camera: one matrix product, one lens
        mine = obs.camera == c
        xc = xyz[obs.point[mine]] @ cam_from_world[c, :, :3].T + cam_from_world[c, :, 3]
        z = np.maximum(xc[:, 2:3], 1e-6)        # a point behind a camera gets a huge residual, not a NaN
        K = cameras.K[c].copy()
        K[:2, :2] *= focal[c, :, None]
        out[mine] = to_pixels(xc[:, :2] / z, K, cameras.dist[c], cameras.fisheye)
    return out


def errors_px(cameras: CameraGroup, obs: Observations, cam_from_world, focal, xyz) -> np.ndarray:
    """``(C,)`` median pixel error per camera over its observations."""
    err = np.linalg.norm(project_observations(cameras, obs, cam_from_world, focal, xyz) - obs.xy, axis=1)
    return np.array([np.median(err[obs.camera == c]) for c in range(len(cameras))])


def _solve_scipy(cameras: CameraGroup, obs: Observations, conf: SelfCalConfig):
    """Free-gauge bundle adjustment: ``(C, 3, 4)`` poses, ``(C, 2)`` focal factors, ``(P, 3)`` points."""
    from scipy.optimize import least_squares
    from scipy.sparse import coo_matrix
    from scipy.spatial.transform import Rotation

    C, P, M = len(cameras), len(obs.xyz), len(obs.camera)
    nc = 7 if conf.refine_focal else 6
    R0, t0 = cameras.R, cameras.t
    sqrt_w = np.sqrt(obs.weight)[:, None]

    def unpack(x):
        cam = x[:nc * C].reshape(C, nc)
        R = Rotation.from_rotvec(cam[:, :3]).as_matrix() @ R0
        poses = np.concatenate([R, (t0 + cam[:, 3:6])[..., None]], axis=-1)
        focal = np.repeat(np.exp(cam[:, 6:7]) if conf.refine_focal else np.ones((C, 1)), 2, axis=1)
        return poses, focal, x[nc * C:].reshape(P, 3)

    def residuals(x):
        poses, focal, xyz = unpack(x)
        return ((project_observations(cameras, obs, poses, focal, xyz) - obs.xy) * sqrt_w).ravel()

    rows = np.repeat(np.arange(2 * M), nc + 3)
    cam_cols = obs.camera[:, None] * nc + np.arange(nc)
    pt_cols = nc * C + obs.point[:, None] * 3 + np.arange(3)
    cols = np.repeat(np.concatenate([cam_cols, pt_cols], 1), 2, axis=0).ravel()
    sparsity = coo_matrix((np.ones(rows.size), (rows, cols)), shape=(2 * M, nc * C + 3 * P))
    x0 = np.concatenate([np.zeros(nc * C), obs.xyz.ravel()])
    sol = least_squares(residuals, x0, jac_sparsity=sparsity, loss=conf.robust_loss, f_scale=conf.robust_scale_px,
                        max_nfev=conf.max_evaluations, method="trf", tr_solver="lsmr",
                        tr_options={"atol": 1e-12, "btol": 1e-12})  # LSMR's default 1e-8 stalls with the
    # cameras unmoved on the Pose2Sim demo (so does x_scale="jac"): the points' steps swamp the cameras' ones
    log.info("least_squares: %s (%d evaluations, cost %.4g -> %.4g)", sol.message, sol.nfev,
             0.5 * np.sum(residuals(x0) ** 2), sol.cost)
    return unpack(sol.x)


def _solve_schur(cameras: CameraGroup, obs: Observations, conf: SelfCalConfig):
    """The same problem by Levenberg-Marquardt on the reduced camera system (:mod:`capture.calibration.schur`):
    each point's 3 coordinates are eliminated exactly, so the camera step is solved exactly too. Camera 0 and
    the largest translation coordinate of the camera farthest from it are held, which fixes the gauge (the
    result is moved back into the input's gauge afterwards anyway)."""
    from scipy.spatial.transform import Rotation

    from capture.calibration.schur import levenberg_marquardt

    C = len(cameras)
    nc = 7 if conf.refine_focal else 6
    R0, t0 = cameras.R, cameras.t
    sqrt_w = np.sqrt(obs.weight)[:, None]

    def unpack(cam, pts):
        R = Rotation.from_rotvec(cam[:, :3]).as_matrix() @ R0
        poses = np.concatenate([R, (t0 + cam[:, 3:6])[..., None]], axis=-1)
        focal = np.repeat(np.exp(cam[:, 6:7]) if conf.refine_focal else np.ones((C, 1)), 2, axis=1)
        return poses, focal, pts[:, :3]

    def residuals(cam, pts):
        return (project_observations(cameras, obs, *unpack(cam, pts)) - obs.xy) * sqrt_w

    free = np.ones((C, nc), bool)
    free[0, :6] = False
    far = int(np.argmax(np.linalg.norm(cameras.centers - cameras.centers[0], axis=1)))
    free[far, 3 + int(np.argmax(np.abs(t0[far])))] = False
    pts0 = np.concatenate([obs.xyz, np.zeros((len(obs.xyz), 3))], 1)   # the solver's blocks are 6 wide
    cam, pts, _, iterations, message = levenberg_marquardt(
        residuals, np.zeros((C, nc)), pts0, obs.camera, obs.point, free, loss=conf.robust_loss,
        scale=conf.robust_scale_px, max_iterations=conf.max_evaluations)
    log.info("Schur LM: %s after %d iterations", message, iterations)
    return unpack(cam, pts)


def keep_gauge(before: np.ndarray, after: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """The similarity ``X' = s R X + t`` from the input world to the solved one that best keeps the input rig.

    Args:
        before: ``(C, 3, 4)`` the input's ``cam_from_world``.
        after: ``(C, 3, 4)`` the solved ``cam_from_world'`` (in the solver's free gauge).

    Returns:
        ``(s, R (3, 3), t (3,))``: R the chordal mean of ``R'_c^T R_c``; s, t the least-squares fit of the solved
        camera centres to ``s R C_c + t``.
    """
    u, _, vt = np.linalg.svd(np.einsum("cji,cjk->ik", after[:, :, :3], before[:, :, :3]))
    R = u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt
    a, b = centers(before), centers(after)
    da, db = a - a.mean(0), b - b.mean(0)
    spread = np.sum(da ** 2)
    s = float(np.sum(db * (da @ R.T)) / spread) if spread > 1e-12 else 1.0
    return s, R, b.mean(0) - s * R @ a.mean(0)


def to_input_world(poses: np.ndarray, xyz: np.ndarray, gauge) -> tuple[np.ndarray, np.ndarray]:
    """Poses ``(C, 3, 4)`` and points ``(P, 3)`` of the solved gauge expressed in the input world (metric)."""
    s, R, t = gauge
    Rn = poses[:, :, :3] @ R
    tn = (np.einsum("cij,j->ci", poses[:, :, :3], t) + poses[:, :, 3]) / s
    return np.concatenate([Rn, tn[..., None]], -1), ((xyz - t) @ R) / s


def refine_rig(cameras: CameraGroup, xy: np.ndarray, score: np.ndarray | None = None,
               conf: SelfCalConfig | None = None) -> SelfCalResult:
    """Refine the cameras' poses (and optionally focal lengths) from the subject's 2D joints.

    Args:
        cameras: the C cameras to refine (their intrinsics are kept, except the focal length with
            ``conf.refine_focal``).
        xy: ``(C, F, J, 2)`` the subject's joints, pixels; NaN where missing.
        score: ``(C, F, J)`` confidences (weights; those below ``conf.score_gate`` are ignored); default 1.
        conf: the settings (default :class:`SelfCalConfig`).

    Returns:
        :class:`SelfCalResult`; ``ok`` is False (with the input rig) when the fit made the error worse.

    Raises:
        ShapeError, InputError: see :func:`gather` (mismatched shapes, degenerate input).
    """
    conf = conf or SelfCalConfig()
    obs = gather(cameras, xy, score, conf)
    start = time.perf_counter()
    if conf.solver == "pycolmap":
        from triangulate.selfcal_colmap import solve_colmap

        poses, focal, xyz = solve_colmap(cameras, obs, conf)
    elif conf.solver == "scipy":
        poses, focal, xyz = _solve_scipy(cameras, obs, conf)
    else:
        poses, focal, xyz = _solve_schur(cameras, obs, conf)
    seconds = time.perf_counter() - start
    poses, xyz = to_input_world(poses, xyz, keep_gauge(cameras.cam_from_world, poses))
    before = errors_px(cameras, obs, cameras.cam_from_world, np.ones((len(cameras), 2)), obs.xyz)
    after = errors_px(cameras, obs, poses, focal, xyz)
    K = cameras.K.copy()
    K[:, :2, :2] *= focal[:, :, None]
    refined = CameraGroup(cameras.names, K, cameras.dist, poses, cameras.image_wh, cameras.fisheye)
    ok = bool(np.all(np.isfinite(after)) and np.mean(after) <= np.mean(before) * 1.001)
    message = (f"refined {len(cameras)} cameras over {len(obs.xy)} observations of {len(xyz)} points: median "
               f"reprojection error {np.mean(before):.2f} -> {np.mean(after):.2f} px (mean over cameras)")
    if not ok:
        message = f"refinement failed: the error did not go down ({np.mean(before):.2f} -> {np.mean(after):.2f} px)"
        refined, after, focal = cameras, before, np.ones((len(cameras), 2))
    rot = rotation_angle_deg(cameras.R, refined.R)
    moved = 1000 * np.linalg.norm(cameras.centers - refined.centers, axis=1)
    return SelfCalResult(ok, message, refined, before, after, rot, moved, np.sqrt(focal.prod(1)), len(obs.xy),
                         len(xyz), seconds)


def knocked_rig(cameras: CameraGroup, which, angle_deg: float, shift_m: float, seed: int = 0) -> CameraGroup:
    """``cameras`` with the cameras ``which`` (indices) turned by ``angle_deg`` about a random axis through their
    centre and moved by ``shift_m`` in a random direction (seeded): a bumped tripod, for tests and benchmarks."""
    rng = np.random.default_rng(seed)
    poses = cameras.cam_from_world.copy()
    for c in which:
        axis, direction = (v / np.linalg.norm(v) for v in rng.normal(size=(2, 3)))
        turned = compose(from_rotvec(np.radians(angle_deg) * axis[None], np.zeros((1, 3)))[0], poses[c])
        turned[:, 3] = -turned[:, :3] @ (centers(poses[c]) + shift_m * direction)
        poses[c] = turned
    return CameraGroup(cameras.names, cameras.K, cameras.dist, poses, cameras.image_wh, cameras.fisheye)


def rig_difference(reference: CameraGroup, rig: CameraGroup) -> tuple[np.ndarray, np.ndarray, float]:
    """How far ``rig`` is from ``reference`` after the similarity that best maps one onto the other
    (:func:`keep_gauge`): ``(C,)`` rotation errors (degrees), ``(C,)`` centre errors (mm, in the reference's
    scale), and the scale of ``rig`` relative to ``reference`` (1 = same metric scale)."""
    gauge = keep_gauge(reference.cam_from_world, rig.cam_from_world)
    poses, _ = to_input_world(rig.cam_from_world, np.zeros((0, 3)), gauge)
    rot = rotation_angle_deg(reference.R, poses[:, :, :3])
    return rot, 1000 * np.linalg.norm(centers(poses) - reference.centers, axis=1), gauge[0]

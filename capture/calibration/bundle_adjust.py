"""Bundle adjustment of a camera rig and rigid board poses.

Unknowns: every camera's ``cam_from_world`` except the reference camera's (it fixes the gauge), every board
view's ``world_from_board`` (6 each: rotation vector, translation in metres) and, optionally, each camera's
intrinsics ``(fx, fy, cx, cy, dist...)`` held near their starting values by a prior (the drift guard). The board
is rigid and metric, so the scale comes from its square size. Residuals are reprojection errors in pixels
under a robust loss.

Two solvers, same problem:

- ``"schur"`` (default): Levenberg-Marquardt on the reduced camera system (:mod:`capture.calibration.schur`).
- ``"scipy"``: ``scipy.optimize.least_squares`` (trf, LSMR, ``x_scale='jac'``) with finite differences over
  the declared Jacobian sparsity. It reaches the same minimum but needs many more iterations (its inexact
  LSMR steps); ``benchmarks/calibration.py`` measures both.

Why not pycolmap's adjuster: COLMAP's problem has free 3D points, not a rigid metric board per view, so
the board (and the scale it gives) would need custom cost functions that pycolmap 4.2 does not expose.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import coo_matrix

from base.poses import from_rotvec, to_rotvec
from capture.calibration.config import CalibrateConfig
from capture.calibration.schur import levenberg_marquardt
from capture.cameras.projection import project_camera_points

log = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class Observations:
    """Board corners seen by the rig, one row per (camera, view, corner).

    Attributes:
        camera: ``(M,)`` camera index.
        view: ``(M,)`` board view index.
        corner: ``(M,)`` corner id (row of the board's corners).
        xy: ``(M, 2)`` detected position, pixels (OpenCV convention).
    """

    camera: np.ndarray
    view: np.ndarray
    corner: np.ndarray
    xy: np.ndarray

    def __len__(self) -> int:
        return len(self.camera)

    def select(self, mask: np.ndarray) -> "Observations":
        """The rows where ``mask (M,)`` is True."""
        return Observations(self.camera[mask], self.view[mask], self.corner[mask], self.xy[mask])


@dataclass(frozen=True, eq=False)
class Intrinsics:
    """Per-camera lens parameters: ``K (C, 3, 3)`` pixels, ``dist (C, 5|4)``, ``fisheye``."""

    K: np.ndarray
    dist: np.ndarray
    fisheye: bool


@dataclass(frozen=True, eq=False)
class AdjustResult:
    """The adjusted rig: ``cam_from_world (C, 3, 4)``, ``world_from_board (V, 3, 4)``, intrinsics, residuals."""

    cam_from_world: np.ndarray
    world_from_board: np.ndarray
    intrinsics: Intrinsics
    residuals: np.ndarray  # (M, 2) pixels, per observation
    nfev: int
    message: str


def to_params(poses: np.ndarray) -> np.ndarray:
    """``(n, 3, 4)`` poses -> ``(n, 6)`` (rotation vector, translation): the solver's parameters."""
    return np.concatenate(to_rotvec(poses), axis=1)


def from_params(params: np.ndarray) -> np.ndarray:
    """``(n, 6)`` (rotation vector, translation) -> ``(n, 3, 4)`` poses."""
    return from_rotvec(params[:, :3], params[:, 3:])


def project_observations(K, dist, fisheye, cam_from_world, world_from_board, points, obs: Observations) -> np.ndarray:
    """Pixels ``(M, 2)`` where each observation's corner projects, with distortion."""
    wb = world_from_board[obs.view]
    xw = np.einsum("mij,mj->mi", wb[:, :, :3], points[obs.corner]) + wb[:, :, 3]
    cw = cam_from_world[obs.camera]
    xc = np.einsum("mij,mj->mi", cw[:, :, :3], xw) + cw[:, :, 3]
    return project_camera_points(xc, K[obs.camera], dist[obs.camera], fisheye)


class _Problem:
    """Packs and unpacks the parameter vector and evaluates residuals."""

    def __init__(self, intr: Intrinsics, cams0, boards0, points, obs, ref, refine_intrinsics, prior_rel, prior_dist):
        self.intr, self.points, self.obs, self.ref = intr, points, obs, ref
        self.n_cam, self.n_view = len(cams0), len(boards0)
        self.free = np.array([c for c in range(self.n_cam) if c != ref], dtype=int)
        self.n_dist = intr.dist.shape[1]
        self.refine = refine_intrinsics
        self.n_intr = 4 + self.n_dist
        self.ref_pose = cams0[ref]
        self.intr0 = self._pack_intrinsics(intr.K, intr.dist)
        f = intr.K[:, 0, 0]
        sigma = np.concatenate([np.repeat((prior_rel * f)[:, None], 4, 1),
                                np.full((self.n_cam, self.n_dist), prior_dist)], axis=1)
        self.prior_weight = 1.0 / sigma
        self.x0 = np.concatenate([to_params(cams0[self.free]).ravel(), to_params(boards0).ravel()]
                                 + ([self.intr0.ravel()] if refine_intrinsics else []))

    @staticmethod
    def _pack_intrinsics(K, dist) -> np.ndarray:
        return np.concatenate([K[:, 0, 0:1], K[:, 1, 1:2], K[:, 0, 2:3], K[:, 1, 2:3], dist], axis=1)

    def unpack(self, x):
        nc = 6 * len(self.free)
        cams = np.empty((self.n_cam, 3, 4))
        cams[self.ref] = self.ref_pose
        cams[self.free] = from_params(x[:nc].reshape(-1, 6))
        boards = from_params(x[nc:nc + 6 * self.n_view].reshape(-1, 6))
        if not self.refine:
            return cams, boards, self.intr
        p = x[nc + 6 * self.n_view:].reshape(self.n_cam, self.n_intr)
        K = np.zeros((self.n_cam, 3, 3))
        K[:, 0, 0], K[:, 1, 1], K[:, 0, 2], K[:, 1, 2], K[:, 2, 2] = p[:, 0], p[:, 1], p[:, 2], p[:, 3], 1.0
        K[:, 0, 1] = self.intr.K[:, 0, 1]
        return cams, boards, Intrinsics(K, p[:, 4:].copy(), self.intr.fisheye)

    def residuals(self, x) -> np.ndarray:
        cams, boards, intr = self.unpack(x)
        px = project_observations(intr.K, intr.dist, intr.fisheye, cams, boards, self.points, self.obs)
        res = (px - self.obs.xy).ravel()
        if not self.refine:
            return res
        p = x[6 * len(self.free) + 6 * self.n_view:].reshape(self.n_cam, self.n_intr)
        return np.concatenate([res, ((p - self.intr0) * self.prior_weight).ravel()])

    def sparsity(self) -> coo_matrix:
        obs, m = self.obs, len(self.obs)
        slot = np.full(self.n_cam, -1)
        slot[self.free] = np.arange(len(self.free))
        rows, cols = [], []
        r = np.repeat(np.arange(2 * m).reshape(m, 2), 6, axis=1)  # (m, 12): both rows of each observation
        k = np.tile(np.arange(6), 2)
        has_cam = slot[obs.camera] >= 0
        rows.append(r[has_cam].ravel())
        cols.append((6 * slot[obs.camera][has_cam, None] + k).ravel())
        rows.append(r.ravel())
        cols.append((6 * len(self.free) + 6 * obs.view[:, None] + k).ravel())
        if self.refine:
            base = 6 * len(self.free) + 6 * self.n_view
            ki = np.arange(self.n_intr)
            ri = np.repeat(np.arange(2 * m).reshape(m, 2), self.n_intr, axis=1)
            rows.append(ri.ravel())
            cols.append((base + self.n_intr * obs.camera[:, None] + np.tile(ki, 2)).ravel())
            n_prior = self.n_cam * self.n_intr
            rows.append(2 * m + np.arange(n_prior))
            cols.append(base + np.arange(n_prior))
        rows, cols = np.concatenate(rows), np.concatenate(cols)
        n_rows = 2 * m + (self.n_cam * self.n_intr if self.refine else 0)
        return coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(n_rows, len(self.x0)))


def bundle_adjust(intrinsics: Intrinsics, cam_from_world: np.ndarray, world_from_board: np.ndarray,
                  points: np.ndarray, obs: Observations, conf: CalibrateConfig | None = None, *,
                  reference: int = 0) -> AdjustResult:
    """Minimise the robust reprojection error of all board corners over camera and board poses.

    Args:
        intrinsics: the cameras' lens parameters (fixed unless ``refine_intrinsics``).
        cam_from_world: ``(C, 3, 4)`` starting camera poses, metres; camera ``reference`` is held fixed.
        world_from_board: ``(V, 3, 4)`` starting board poses, metres.
        points: ``(N, 3)`` board corner coordinates, metres.
        obs: the observations (camera, view and corner indices, pixels).
        conf: the ``[calibrate]`` table (None: its defaults): the robust ``loss`` (:mod:`base.losses`) and
            ``loss_scale_px``; ``refine_intrinsics`` also adjusts ``fx, fy, cx, cy`` and distortion, with a prior
            of standard deviation ``intrinsics_prior_rel * fx`` (pixels) on the first four and
            ``distortion_prior`` on each coefficient (a deviation of one standard deviation costs as much as one
            corner 1 px off); ``max_iterations`` bounds the iterations (``schur``) or function evaluations
            (``scipy``) of the ``ba_solver``.
        reference: the camera whose pose is held fixed (the gauge).

    Returns:
        :class:`AdjustResult` (residuals are per observation, pixels, before the robust loss).
    """
    conf = CalibrateConfig() if conf is None else conf
    loss, loss_scale_px, max_nfev, solver = conf.loss, conf.loss_scale_px, conf.max_iterations, conf.ba_solver
    problem = _Problem(intrinsics, np.asarray(cam_from_world, float), np.asarray(world_from_board, float),
                       np.asarray(points, float), obs, reference, conf.refine_intrinsics, conf.intrinsics_prior_rel,
                       conf.distortion_prior)
    if solver == "schur":
        x, nfev, message = _solve_schur(problem, loss, loss_scale_px, max_nfev)
    elif solver == "scipy":
        solution = least_squares(problem.residuals, problem.x0, jac_sparsity=problem.sparsity(), method="trf",
                                 loss=loss, f_scale=loss_scale_px, x_scale="jac", tr_solver="lsmr",
                                 ftol=1e-10, xtol=1e-10, gtol=1e-10, max_nfev=max_nfev)
        x, nfev, message = solution.x, solution.nfev, solution.message
    else:
        raise ValueError(f"solver must be 'schur' or 'scipy', got {solver!r}")
    cams, boards, intr = problem.unpack(x)
    residuals = project_observations(intr.K, intr.dist, intr.fisheye, cams, boards, problem.points, obs) - obs.xy
    log.info("bundle adjustment (%s): %d observations, %d iterations, RMS %.3f px (%s)", solver, len(obs), nfev,
             float(np.sqrt(np.mean(np.sum(residuals ** 2, 1)))), message)
    return AdjustResult(cams, boards, intr, residuals, int(nfev), str(message))


def _solve_schur(problem: _Problem, loss: str, scale: float, max_iterations: int):
    """Run :func:`~capture.calibration.schur.levenberg_marquardt` on ``problem``; returns ``(x, iterations, "
      "message)``."""
    n_free, n_view = len(problem.free), problem.n_view
    x0 = problem.x0
    pose = np.zeros((problem.n_cam, 6))
    pose[problem.free] = x0[:6 * n_free].reshape(-1, 6)
    pose[problem.ref] = to_params(problem.ref_pose[None])[0]
    cams = np.concatenate([pose, problem.intr0], axis=1) if problem.refine else pose
    boards = x0[6 * n_free:6 * n_free + 6 * n_view].reshape(-1, 6)
    free = np.ones(cams.shape, bool)
    free[problem.ref, :6] = False
    prior = None
    if problem.refine:
        weight = np.zeros(cams.shape)
        weight[:, 6:] = problem.prior_weight
        prior = (cams.copy(), weight)

    def to_x(c, b):
        parts = [c[problem.free, :6].ravel(), b.ravel()]
        return np.concatenate(parts + ([c[:, 6:].ravel()] if problem.refine else []))

    def residual_fn(c, b):
        return problem.residuals(to_x(c, b))[:2 * len(problem.obs)].reshape(-1, 2)

    cams, boards, _, iterations, message = levenberg_marquardt(
        residual_fn, cams, boards, problem.obs.camera, problem.obs.view, free, loss=loss, scale=scale,
        prior=prior, max_iterations=max_iterations)
    return to_x(cams, boards), iterations, message

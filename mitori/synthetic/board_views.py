"""Rendered calibration-board images with known truth: intrinsics, board poses, distortion, blur and noise.

A view is rendered by ray casting: every pixel's undistorted ray (exact Newton inversion of the camera's lens
model, computed once per camera on a coarse grid and interpolated bilinearly) is intersected with the board
plane and the board texture is sampled there. The texture is taken from a pyramid (area-averaged halvings of a
256 px-per-square master) at the level no finer than the image's sampling of the board, so edges are
anti-aliased without biasing corner positions. Only the front face of the board is drawn.

Pixels follow OpenCV (top-left pixel centre (0, 0)); poses are ``cam_from_board (3, 4)`` or
``world_from_board (3, 4)`` in metres, with the board frame of :mod:`capture.calibration.boards`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from base.poses import compose
from capture.calibration.boards import Board, BoardDetection, CharucoBoard
from capture.cameras.group import CameraGroup

_MASTER_PPS = 256  # texture pixels per square of the pyramid's finest level
_MARGIN_SQUARES = 1.0
BACKGROUND = 100  # grey level of everything that is not the board


@lru_cache(maxsize=32)
def _texture(board: Board, px_per_square: int) -> np.ndarray:
    """The board texture at ``px_per_square`` (a power of two <= 256), area-averaged from the master."""
    if px_per_square >= _MASTER_PPS:
        return board.render(_MASTER_PPS, _MARGIN_SQUARES).astype(np.float32)
    finer = _texture(board, px_per_square * 2)
    return cv2.resize(finer, (finer.shape[1] // 2, finer.shape[0] // 2), interpolation=cv2.INTER_AREA)


def pixel_rays(camera: CameraGroup, index: int = 0, stride: int = 8) -> np.ndarray:
    """``(H, W, 2)`` float32 undistorted normalised coordinates (x/z, y/z) of every pixel of camera ``index``.

    The exact inverse of the lens model is evaluated every ``stride`` pixels and interpolated bilinearly (the
    map is smooth: the interpolation error is below 1e-4 px for the lenses of :mod:`mitori.synthetic.camera_rigs`).
    """
    w, h = (int(v) for v in camera.image_wh[index])
    xs, ys = np.arange(0, w - 1 + stride, stride), np.arange(0, h - 1 + stride, stride)
    grid = np.stack(np.meshgrid(xs, ys), axis=-1).astype(float)
    coarse = camera.subset([index]).undistort(grid[None])[0].astype(np.float32)
    mx, my = np.meshgrid(np.arange(w, dtype=np.float32) / stride, np.arange(h, dtype=np.float32) / stride)
    return cv2.remap(coarse, mx, my, cv2.INTER_LINEAR)


def _outline(board: Board, n: int = 16) -> np.ndarray:
    """``(4 n, 3)`` points along the edge of the printed board (grid plus margin), board frame, metres."""
    sx, sy = board.squares
    m = _MARGIN_SQUARES * board.square_m
    x0, x1, y0, y1 = -m, sx * board.square_m + m, -m, sy * board.square_m + m
    s = np.linspace(0, 1, n, endpoint=False)
    edges = [(x0 + (x1 - x0) * s, np.full(n, y0)), (np.full(n, x1), y0 + (y1 - y0) * s),
             (x1 - (x1 - x0) * s, np.full(n, y1)), (np.full(n, x0), y1 - (y1 - y0) * s)]
    return np.concatenate([np.stack([x, y, np.zeros(n)], 1) for x, y in edges])


def _level(camera: CameraGroup, board: Board, cam_from_board: np.ndarray) -> int:
    """Texture pixels per square: the largest power of two not finer than the image samples the board."""
    sx, sy = board.squares
    centre = np.array([sx, sy, 0.0]) * board.square_m / 2
    d = 0.01
    pts = centre + np.array([[0, 0, 0], [d, 0, 0], [0, d, 0]])
    cam = pts @ cam_from_board[:, :3].T + cam_from_board[:, 3]
    if np.any(cam[:, 2] <= 0):
        return 8
    px = camera.distort((cam[:, :2] / cam[:, 2:])[None])[0]
    jac = np.stack([px[1] - px[0], px[2] - px[0]], 1) / d
    px_per_square = np.linalg.svd(jac, compute_uv=False)[-1] * board.square_m
    return int(2 ** np.clip(np.floor(np.log2(max(px_per_square, 1.0))), 2, np.log2(_MASTER_PPS)))


def _roi(camera: CameraGroup, board: Board, cam_from_board: np.ndarray) -> tuple[int, int, int, int] | None:
    """Pixel box ``(x0, y0, x1, y1)`` holding the board's image, or None when it is not seen from the front."""
    w, h = (int(v) for v in camera.image_wh[0])
    R, t = cam_from_board[:, :3], cam_from_board[:, 3]
    if (-R.T @ t)[2] >= 0:  # the camera is behind the printed face
        return None
    cam = _outline(board) @ R.T + t
    if np.any(cam[:, 2] <= 1e-6):
        return 0, 0, w, h
    px = camera.distort((cam[:, :2] / cam[:, 2:])[None])[0]
    x0, y0 = np.floor(px.min(0)).astype(int) - 2
    x1, y1 = np.ceil(px.max(0)).astype(int) + 3
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
    return (x0, y0, x1, y1) if x1 > x0 and y1 > y0 else None


def render_board(camera: CameraGroup, board: Board, cam_from_board: np.ndarray, *, rays: np.ndarray | None = None,
                 blur_px: float = 0.0, noise: float = 0.0, rng: np.random.Generator | None = None) -> np.ndarray:
    """Render what a one-camera ``camera`` sees of ``board`` at ``cam_from_board (3, 4)``.

    The background is a flat grey; blur and noise are applied around the board only (that is all a
    detector looks at, and it keeps a 1920 x 1080 view to a few milliseconds).

    Args:
        camera: a one-camera :class:`CameraGroup` (its pose is ignored; ``cam_from_board`` places the board).
        board: the board.
        cam_from_board: ``(3, 4)`` board-to-camera pose, metres.
        rays: the camera's :func:`pixel_rays` (computed when None; pass it when rendering many views).
        blur_px: standard deviation of a Gaussian blur, pixels (0: none).
        noise: standard deviation of additive Gaussian noise, grey levels (0: none; needs ``rng``).
        rng: the generator of the noise.

    Returns:
        ``(H, W)`` uint8 grey image.
    """
    w, h = (int(v) for v in camera.image_wh[0])
    image = np.full((h, w), BACKGROUND, np.uint8)
    roi = _roi(camera, board, cam_from_board)
    if roi is None:
        return image
    pad = int(np.ceil(4 * blur_px)) + 2  # blur and noise are applied to the board's box padded by this
    x0, y0, x1, y1 = roi
    X0, Y0, X1, Y1 = max(x0 - pad, 0), max(y0 - pad, 0), min(x1 + pad, w), min(y1 + pad, h)
    patch = np.full((Y1 - Y0, X1 - X0), BACKGROUND, np.float32)
    rays = pixel_rays(camera) if rays is None else rays
    patch[y0 - Y0:y1 - Y0, x0 - X0:x1 - X0] = _cast(board, cam_from_board, rays[y0:y1, x0:x1],
                                                     _level(camera, board, cam_from_board))
    if blur_px > 0:
        patch = cv2.GaussianBlur(patch, (0, 0), blur_px, borderType=cv2.BORDER_REPLICATE)
    if noise > 0:
        patch += (rng or np.random.default_rng(0)).standard_normal(patch.shape, dtype=np.float32) * np.float32(noise)
    image[Y0:Y1, X0:X1] = np.clip(np.rint(patch), 0, 255).astype(np.uint8)
    return image


def _cast(board: Board, cam_from_board: np.ndarray, rays: np.ndarray, px_per_square: int) -> np.ndarray:
    """Sample the board texture where the ``(h, w, 2)`` rays hit the board plane; background elsewhere."""
    R, t = cam_from_board[:, :3].astype(np.float32), cam_from_board[:, 3].astype(np.float32)
    d = np.concatenate([rays, np.ones(rays.shape[:2] + (1,), np.float32)], axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = (R[:, 2] @ t) / (d @ R[:, 2])
    hit = d * lam[..., None] - t
    bx, by = hit @ R[:, 0], hit @ R[:, 1]
    scale = px_per_square / board.square_m
    offset = _MARGIN_SQUARES * px_per_square - 0.5
    mx, my = bx * scale + offset, by * scale + offset
    behind = ~(lam > 0)
    mx[behind], my[behind] = -1e4, -1e4
    return cv2.remap(_texture(board, px_per_square), mx.astype(np.float32), my.astype(np.float32),
                     cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=BACKGROUND)


def _rotation(rx: float, ry: float, rz: float) -> np.ndarray:
    """``Rz @ Ry @ Rx``, radians."""
    cx, sx, cy, sy, cz, sz = np.cos(rx), np.sin(rx), np.cos(ry), np.sin(ry), np.cos(rz), np.sin(rz)
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _board_centre(board: Board) -> np.ndarray:
    sx, sy = board.squares
    return np.array([sx * board.square_m / 2, sy * board.square_m / 2, 0.0])


def _inside(camera: CameraGroup, board: Board, cam_from_board: np.ndarray, margin_px: float) -> bool:
    """Every corner of ``board`` projects inside the image with ``margin_px`` to spare."""
    cam = board.corners @ cam_from_board[:, :3].T + cam_from_board[:, 3]
    if np.any(cam[:, 2] <= 0):
        return False
    px = camera.distort((cam[:, :2] / cam[:, 2:])[None])[0]
    w, h = camera.image_wh[0]
    return bool(np.all((px >= margin_px) & (px <= [w - 1 - margin_px, h - 1 - margin_px])))


def intrinsic_board_poses(camera: CameraGroup, board: Board, n_views: int, seed: int = 0, tilt_deg: float = 40.0,
                          fill: float = 0.45, margin_px: float = 20.0, spread: float = 0.7) -> np.ndarray:
    """``(V, 3, 4)`` ``cam_from_board`` poses of a board held in front of a one-camera ``camera``.

    The board spans about ``fill`` of the image width, its centre drawn uniformly over the central ``spread``
    of the image (width and height), tilted up to
    ``tilt_deg`` about its x and y axes (0: every view fronto-parallel) and turned up to 20° in plane; every
    corner lies inside the image (draws that leave it are redrawn).
    """
    rng = np.random.default_rng(seed)
    w, h = camera.image_wh[0]
    f = camera.K[0, 0, 0]
    sx, sy = board.squares
    depth = f * sx * board.square_m / (fill * w)
    poses = []
    while len(poses) < n_views:
        lo, hi = (1 - spread) / 2, (1 + spread) / 2
        u, v = rng.uniform([lo * w, lo * h], [hi * w, hi * h])
        ray = camera.undistort(np.array([[[u, v]]]))[0, 0]
        tilt = np.deg2rad(tilt_deg)
        R = _rotation(rng.uniform(-tilt, tilt), rng.uniform(-tilt, tilt), np.deg2rad(rng.uniform(-20, 20)))
        centre = np.array([ray[0], ray[1], 1.0]) * depth * rng.uniform(0.85, 1.15)
        pose = np.concatenate([R, (centre - R @ _board_centre(board))[:, None]], axis=1)
        if _inside(camera, board, pose, margin_px):
            poses.append(pose)
    return np.array(poses)


def rig_board_poses(rig: CameraGroup, board: Board, n_views: int, seed: int = 0, centre=(0.0, 0.0, 1.0),
                    radius_m: float = 1.0, height_m: float = 0.5, tilt_deg: float = 25.0,
                    floor_view: bool = False) -> np.ndarray:
    """``(V, 3, 4)`` ``world_from_board`` poses of a board waved through the volume a rig looks at.

    Each board centre is uniform in a vertical cylinder (``radius_m``, ``centre[2] ± height_m``); its printed
    face points toward a randomly chosen camera, turned up to ±35° about the vertical and ``tilt_deg`` about
    the horizontal, so a view is seen by that camera and often by its neighbours (within about 60°: views
    turned halfway between two cameras measured several times less accurate, see ``tests/capture/test_rig.py``).
    With ``floor_view``, view 0
    is the board lying face up on the floor with its origin at the world origin, board x along world x
    (``world_from_board = [diag(1, -1, -1) | 0]``): calibrating with ``floor_view=0`` then recovers the world frame.
    """
    rng = np.random.default_rng(seed)
    poses = []
    if floor_view:
        poses.append(np.concatenate([np.diag([1.0, -1.0, -1.0]), np.zeros((3, 1))], axis=1))
    while len(poses) < n_views:
        r, phi = radius_m * np.sqrt(rng.uniform()), rng.uniform(0, 2 * np.pi)
        pos = np.asarray(centre, float) + [r * np.cos(phi), r * np.sin(phi), rng.uniform(-height_m, height_m)]
        toward = rig.centers[rng.integers(len(rig))] - pos
        yaw = np.arctan2(toward[1], toward[0]) + np.deg2rad(rng.uniform(-35, 35))
        pitch = np.deg2rad(rng.uniform(-tilt_deg, tilt_deg))
        face = np.array([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), np.sin(pitch)])
        z = -face  # board z points into the board, away from the cameras that read it
        x = np.cross([0.0, 0.0, 1.0], z)
        x /= np.linalg.norm(x)
        R = np.stack([x, np.cross(z, x), z], axis=1)
        R = R @ _rotation(0.0, 0.0, np.deg2rad(rng.uniform(-30, 30)))
        poses.append(np.concatenate([R, (pos - R @ _board_centre(board))[:, None]], axis=1))
    return np.array(poses)


class RenderedViews(Sequence):
    """One camera's images of a moving board, rendered on access (so a long sequence costs no memory).

    ``views[v]`` is the ``(H, W)`` uint8 image of view ``v``; the noise of view ``v`` is seeded by
    ``(seed, camera index, v)``, so any image can be re-rendered alone, bit-identically.
    """

    def __init__(self, rig: CameraGroup, index: int, board: Board, world_from_board: np.ndarray, seed: int,
                 blur_px: float, noise: float):
        self._camera = rig.subset([index])
        self._index, self._board, self._seed = index, board, seed
        self._poses = compose(rig.cam_from_world[index], world_from_board)
        self._blur, self._noise = blur_px, noise
        self._rays = None

    def __len__(self) -> int:
        return len(self._poses)

    def __getitem__(self, v):
        if isinstance(v, slice):
            return [self[i] for i in range(len(self))[v]]
        if self._rays is None:
            self._rays = pixel_rays(self._camera)
        rng = np.random.default_rng([self._seed, self._index, int(v) % len(self)])
        return render_board(self._camera, self._board, self._poses[v], rays=self._rays, blur_px=self._blur,
                            noise=self._noise, rng=rng)


@dataclass(frozen=True, eq=False)
class BoardViews:
    """Synchronised rendered views of one board by every camera of a rig.

    Attributes:
        images: camera name -> its ``V`` images (rendered lazily, in view order).
        world_from_board: ``(V, 3, 4)`` true board poses, metres.
        board: the board.
    """

    images: dict[str, RenderedViews]
    world_from_board: np.ndarray
    board: Board


def render_charuco_views(rig: CameraGroup, board: CharucoBoard, n_views: int, seed: int = 0, blur: float = 0.8,
                         noise: float = 2.0, floor_view: bool = True, **pose_options) -> BoardViews:
    """Render ``n_views`` synchronised views of ``board`` moving through ``rig``'s shared volume.

    Args:
        rig: the true cameras (with their distortion).
        board: the ChArUco board.
        n_views: number of board poses ``V``.
        seed: seeds the poses and the noise.
        blur: Gaussian blur, pixels.
        noise: Gaussian noise, grey levels.
        floor_view: make view 0 the board lying on the floor at the world origin (see :func:`rig_board_poses`).
        pose_options: passed to :func:`rig_board_poses` (``centre``, ``radius_m``, ``height_m``, ``tilt_deg``).

    Returns:
        :class:`BoardViews`; ``images[name][v]`` renders on access.
    """
    poses = rig_board_poses(rig, board, n_views, seed, floor_view=floor_view, **pose_options)
    images = {name: RenderedViews(rig, c, board, poses, seed, blur, noise) for c, name in enumerate(rig.names)}
    return BoardViews(images, poses, board)


def board_detections(rig: CameraGroup, board: Board, world_from_board: np.ndarray, noise_px: float = 0.5,
                     seed: int = 0, max_angle_deg: float = 75.0, margin_px: float = 5.0) -> dict[str, list]:
    """Detections without images: true corner projections plus Gaussian noise, for fast rig tests.

    A corner is detected by a camera when the board's printed face is turned toward it by less than
    ``max_angle_deg`` (grazing views are not decodable) and it projects ``margin_px`` inside the image.

    Returns:
        camera name -> ``V`` :class:`BoardDetection` (falsy where the camera saw nothing).
    """
    rng = np.random.default_rng(seed)
    out = {}
    for c, name in enumerate(rig.names):
        one = rig.subset([c])
        w, h = rig.image_wh[c]
        dets = []
        for pose in compose(rig.cam_from_world[c], world_from_board):
            cam = board.corners @ pose[:, :3].T + pose[:, 3]
            normal = -pose[:, 2]  # the printed face's outward normal, camera frame
            cos = -(cam @ normal) / np.linalg.norm(cam, axis=1)
            ok = (cam[:, 2] > 0) & (cos > np.cos(np.deg2rad(max_angle_deg)))
            px = one.distort((cam[:, :2] / np.where(ok, cam[:, 2], 1.0)[:, None])[None])[0]
            px = px + rng.normal(0.0, noise_px, px.shape)
            ok &= np.all((px >= margin_px) & (px <= [w - 1 - margin_px, h - 1 - margin_px]), axis=1)
            ids = np.flatnonzero(ok)
            dets.append(BoardDetection(ids, px[ids], (int(w), int(h))) if len(ids) >= 4 else
                        BoardDetection.failed((int(w), int(h)), "board not in view"))
        out[name] = dets
    return out

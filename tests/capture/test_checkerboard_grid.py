"""Checkerboard grids: wrong grids rejected with a reason, detection repeatable, a physical order on odd x even."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from capture.calibration.boards import Checkerboard
from capture.calibration.checkerboard_grid import grid_homography, pattern_correlation, validate_grid
from capture.calibration.intrinsics import detect_views
from capture.footage.image_files import read_image
from mitori.synthetic.board_views import intrinsic_board_poses, pixel_rays, render_board
from mitori.synthetic.camera_rigs import ring_rig

DEMO = Path(__file__).parents[1] / "data" / "pose2sim_checkerboard"
DEMO_BOARD = Checkerboard(4, 7, 0.06)


@pytest.fixture(scope="module")
def demo_image():
    return read_image(DEMO / "cam01_05_half.jpg", colour=False)


def test_demo_grid_on_the_shirt_is_rejected(demo_image):
    bad = np.loadtxt(DEMO / "cam01_05_half_bad_grid.txt")
    xy, reason = validate_grid(demo_image, bad, 4, 7)
    assert xy is None and "homography residual" in reason
    # measured: 46.0 px on this half-size crop (91.9 px at full size) against 0.2 px for the detected board
    assert grid_homography(bad, 4, 7)[1] > 40


def test_demo_board_detected_repeatably(demo_image):
    first = DEMO_BOARD.detect(demo_image)
    assert first, first.reason
    # measured: homography residual 0.2 px, pattern correlation 0.9+ (threshold 0.5)
    H, residual = grid_homography(first.xy, 4, 7)
    assert residual < 1.0 and pattern_correlation(demo_image, H, 4, 7) > 0.8
    for images in ([demo_image.copy()], [DEMO / "cam01_05_half.jpg"], [str(DEMO / "cam01_05_half.jpg")]):
        again = detect_views(images, DEMO_BOARD)[0][0]
        np.testing.assert_array_equal(again.xy, first.xy)  # same input, same corners: Path, str or array


def test_plane_grid_on_texture_is_rejected(demo_image):
    good = DEMO_BOARD.detect(demo_image)
    shirt = np.random.default_rng(0).integers(0, 255, demo_image.shape, dtype=np.uint8)  # no board under the grid
    xy, reason = validate_grid(shirt, good.xy, 4, 7)
    assert xy is None and "checkerboard pattern" in reason


def test_grid_outside_the_image_is_rejected(demo_image):
    good = DEMO_BOARD.detect(demo_image)
    xy, reason = validate_grid(demo_image, good.xy + [0, demo_image.shape[0]], 4, 7)
    assert xy is None and "outside the image" in reason


@pytest.fixture(scope="module")
def camera():
    return ring_rig(2, image_wh=(800, 600), focal_px=700, k1=-0.2, seed=1).subset([0])


def _turned(pose, board, quarter_turns):
    """``pose`` with the board turned in its plane about its centre by ``quarter_turns`` x 90 degrees."""
    a = np.pi / 2 * quarter_turns
    R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    centre = np.array([*board.squares, 0]) * board.square_m / 2
    return np.hstack([pose[:, :3] @ R, (pose[:, :3] @ (centre - R @ centre) + pose[:, 3])[:, None]])


@pytest.mark.parametrize("quarter_turns", [0, 1, 2, 3])
def test_odd_by_even_order_is_physical(camera, quarter_turns):
    board = Checkerboard(5, 4, 0.04)
    assert board.unambiguous and not Checkerboard(8, 6, 0.03).unambiguous
    pose = _turned(intrinsic_board_poses(camera, board, 1, seed=7, fill=0.35, spread=0.3)[0], board, quarter_turns)
    det = board.detect(render_board(camera, board, pose, rays=pixel_rays(camera), blur_px=0.7))
    assert det, det.reason
    cam = board.corners @ pose[:, :3].T + pose[:, 3]
    truth = camera.distort((cam[:, :2] / cam[:, 2:])[None])[0]
    assert np.abs(det.xy - truth).max() < 0.5  # every id where it physically is, whichever way the board is turned

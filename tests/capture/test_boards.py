"""Boards: render, detect with sub-pixel accuracy against the true projections, and fail softly."""

from __future__ import annotations

import numpy as np
import pytest

from base.errors import InputError
from capture.calibration.boards import BoardDetection, CharucoBoard, Checkerboard, as_gray, board_from_spec
from mitori.synthetic.board_views import intrinsic_board_poses, pixel_rays, render_board
from mitori.synthetic.camera_rigs import ring_rig

CHARUCO = CharucoBoard(7, 5, 0.04, 0.03)
CHECKER = Checkerboard(8, 6, 0.03)


@pytest.fixture(scope="module")
def camera():
    return ring_rig(2, image_wh=(800, 600), focal_px=700, k1=-0.2, seed=1).subset([0])


def _truth(camera, board, pose, ids):
    cam = board.corners[ids] @ pose[:, :3].T + pose[:, 3]
    return camera.distort((cam[:, :2] / cam[:, 2:])[None])[0]


@pytest.mark.parametrize("board", [CHARUCO, CHECKER], ids=["charuco", "checkerboard"])
def test_detects_rendered_corners_subpixel(camera, board):
    # Measured over 6 views (blur 0.7 px, noise 2 grey levels): RMS 0.03-0.05 px, max 0.17 px.
    rays = pixel_rays(camera)
    errors = []
    for k, pose in enumerate(intrinsic_board_poses(camera, board, 6, seed=2)):
        image = render_board(camera, board, pose, rays=rays, blur_px=0.7, noise=2.0, rng=np.random.default_rng(k))
        det = board.detect(image)
        assert det, det.reason
        assert np.all(np.diff(det.ids) > 0) and det.image_wh == (800, 600)
        errors.append(det.xy - _truth(camera, board, pose, det.ids))
    errors = np.concatenate(errors)
    assert np.sqrt(np.mean(errors ** 2)) < 0.15
    assert np.abs(errors).max() < 0.5


def test_checkerboard_found_whole(camera):
    pose = intrinsic_board_poses(camera, CHECKER, 1, seed=3)[0]
    det = CHECKER.detect(render_board(camera, CHECKER, pose))
    assert len(det) == CHECKER.n_corners == 48


@pytest.mark.parametrize("board", [CHARUCO, CHECKER], ids=["charuco", "checkerboard"])
def test_blank_image_fails_softly(board):
    det = board.detect(np.full((480, 640), 128, np.uint8))
    assert not det and "contrast" in det.reason and len(det) == 0


def test_wrong_size_checkerboard_fails_softly(camera):
    pose = intrinsic_board_poses(camera, CHECKER, 1, seed=3)[0]
    image = render_board(camera, CHECKER, pose)
    det = Checkerboard(9, 7, 0.03).detect(image)
    assert not det and "9x7" in det.reason


def test_wrong_charuco_board_fails_softly(camera):
    big = CharucoBoard(10, 7, 0.03, 0.022)
    pose = intrinsic_board_poses(camera, big, 1, seed=4)[0]
    det = CharucoBoard(4, 3, 0.03, 0.022).detect(render_board(camera, big, pose))
    assert not det and det.reason


def test_partial_views(camera):
    pose = intrinsic_board_poses(camera, CHARUCO, 1, seed=5)[0]
    image = render_board(camera, CHARUCO, pose)
    cols = np.flatnonzero(image.min(axis=0) < 50)
    image[:, (cols[0] + cols[-1]) // 2:] = 100  # hide the right half of the board
    part = CHARUCO.detect(image)
    assert part and 4 <= len(part) < CHARUCO.n_corners  # ChArUco: the visible corners, ids still right
    pose = intrinsic_board_poses(camera, CHECKER, 1, seed=5)[0]
    image = render_board(camera, CHECKER, pose)
    cols = np.flatnonzero(image.min(axis=0) < 50)
    image[:, (cols[0] + cols[-1]) // 2:] = 100
    assert not CHECKER.detect(image)  # a checkerboard is found whole or not at all


def test_printable_render_and_self_detection():
    image = CHARUCO.render(px_per_square=60)
    assert image.shape == (5 * 60 + 120, 7 * 60 + 120) and image.dtype == np.uint8
    det = CHARUCO.detect(image)
    assert len(det) == CHARUCO.n_corners
    # board point (X, Y) sits at pixel (X / square + margin) * pps - 0.5 (OpenCV pixel centres)
    expected = (CHARUCO.corners[det.ids, :2] / CHARUCO.square_m + 1) * 60 - 0.5
    np.testing.assert_allclose(det.xy, expected, atol=0.25)  # sharp, unblurred edges: measured 0.18 px
    assert len(CHECKER.detect(CHECKER.render(40))) == 48


def test_detection_accepts_opencv4_shape():
    det = BoardDetection(np.array([3, 1]), np.zeros((2, 1, 2)), (640, 480))
    assert det.xy.shape == (2, 2) and det.ids.tolist() == [1, 3]


def test_bad_boards_and_images():
    with pytest.raises(InputError, match="marker_m"):
        CharucoBoard(5, 5, 0.03, 0.04)
    with pytest.raises(InputError, match="dictionary"):
        CharucoBoard(5, 5, 0.04, 0.03, "DICT_9X9")
    with pytest.raises(InputError, match="markers needed"):
        CharucoBoard(12, 12, 0.04, 0.03, "DICT_4X4_50")
    with pytest.raises(InputError, match="inner corners"):
        Checkerboard(1, 5, 0.03)
    with pytest.raises(InputError, match="kind"):
        board_from_spec("circles", 5, 5, 0.03)
    with pytest.raises(InputError, match="shape"):
        as_gray(np.zeros((10, 10, 2)))
    assert board_from_spec("checkerboard", 10, 7, 0.02) == Checkerboard(9, 6, 0.02)

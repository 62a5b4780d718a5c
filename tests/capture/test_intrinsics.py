"""Intrinsics on rendered boards with known truth: accuracy, view rejection, warnings and bad inputs."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from base.errors import InputError
from capture.calibration.boards import CharucoBoard, Checkerboard
from capture.calibration.config import CalibrateConfig
from capture.calibration.intrinsics import calibrate_intrinsics, detect_views
from capture.cameras.group import CameraGroup
from mitori.synthetic.board_views import intrinsic_board_poses, pixel_rays, render_board

CHARUCO = CharucoBoard(7, 5, 0.04, 0.03)
CHECKER = Checkerboard(8, 6, 0.03)
WH = (800, 600)


def _camera(fisheye: bool) -> CameraGroup:
    K = np.array([[700.0, 0, 405.3], [0, 701.2, 291.8], [0, 0, 1]])
    dist = [0.04, -0.01, 0.002, -0.0005] if fisheye else [-0.2, 0.03, 4e-4, -3e-4, 0.0]
    return CameraGroup(("cam",), K[None], np.array([dist]), np.eye(3, 4)[None], np.array([WH], float), fisheye)


def _render(camera, board, n_views, seed, **pose_options):
    rays = pixel_rays(camera)
    poses = intrinsic_board_poses(camera, board, n_views, seed=seed, **pose_options)
    return [render_board(camera, board, p, rays=rays, blur_px=0.7, noise=2.0, rng=np.random.default_rng([seed, k]))
            for k, p in enumerate(poses)]


@pytest.mark.parametrize("fisheye", [False, True], ids=["pinhole", "fisheye"])
@pytest.mark.parametrize("board", [CHARUCO, CHECKER], ids=["charuco", "checkerboard"])
def test_known_intrinsics(board, fisheye):
    # The floors: focal <= 0.2 %, principal point <= 2 px. Measured with 16 views (blur 0.7 px,
    # noise 2 grey levels): focal error <= 0.065 %, principal point <= 0.73 px over the four cases.
    camera = _camera(fisheye)
    result = calibrate_intrinsics(_render(camera, board, 16, seed=11), board, CalibrateConfig(fisheye=fisheye))
    assert result, result.reason
    f_err = 100 * np.abs(result.K[[0, 1], [0, 1]] / camera.K[0][[0, 1], [0, 1]] - 1)
    assert f_err.max() <= 0.2
    assert np.linalg.norm(result.K[:2, 2] - camera.K[0, :2, 2]) <= 2.0
    assert result.rms_px < 0.3 and result.used.all() and not result.rejected
    assert result.dist.shape == ((4,) if fisheye else (5,))
    if not fisheye:
        assert abs(result.dist[0] + 0.2) < 0.02  # k1 = -0.2 recovered (measured within 0.01)


def test_rejects_views_with_reasons(caplog):
    camera = _camera(False)
    images = _render(camera, CHARUCO, 8, seed=12)
    blank = np.full((WH[1], WH[0]), 100, np.uint8)
    few = images[0].copy()
    cols = np.flatnonzero(few.min(axis=0) < 50)
    few[:, cols[0] + 25:] = 100  # only the first column of corners remains
    result = calibrate_intrinsics(images + [blank, few], CHARUCO, CalibrateConfig(min_corners=8), camera="cam_7")
    assert result and result.used[:8].all()
    # each rejection is on the console, naming the camera (a rig logs several cameras' views)
    assert "cam_7: view array[8] not used: image has no contrast" in caplog.text
    assert "contrast" in result.rejected[8]
    assert set(result.rejected) == {8, 9}
    assert np.isnan(result.view_rms_px[8]) and np.isnan(result.cam_from_board[9]).all()


def test_many_kinds_of_rejection_are_one_counted_line(caplog):
    from capture.calibration.intrinsics import log_rejected

    labels = [f"v{i}" for i in range(10)]
    rejected = {0: "image has no contrast (blank?)", 1: "image has no contrast (blank?)", 2: "too few corners (6 < 8)",
                3: "only 3 corners found, need 4", 4: "no ChArUco corners found (0 markers of DICT_4X4_50)"}
    with caplog.at_level("INFO"):
        log_rejected(rejected, labels, "cam_2")
    warnings = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    assert warnings == ["cam_2: 5 of 10 views not used: 2 image has no contrast, 2 too few corners, 1 no ChArUco "
                        "corners found (each view's reason: -v, or the calibration report)"]
    assert "cam_2: view v3 not used: only 3 corners found, need 4" in caplog.text        # the details at INFO


def test_outlier_view_rejected():
    camera = _camera(False)
    detections, _ = detect_views(_render(camera, CHARUCO, 8, seed=13), CHARUCO)
    bad = detections[3]
    shifted = type(bad)(bad.ids, bad.xy + np.random.default_rng(0).normal(0, 4.0, bad.xy.shape), bad.image_wh)
    result = calibrate_intrinsics(detections[:3] + [shifted] + detections[4:], CHARUCO)
    assert result and not result.used[3] and "outlier" in result.rejected[3]


def test_too_few_views_is_a_failed_result():
    camera = _camera(False)
    result = calibrate_intrinsics(_render(camera, CHARUCO, 2, seed=14), CHARUCO)
    assert not result and "usable views" in result.reason and np.isnan(result.K).all()


def test_fronto_parallel_views_warned(caplog):
    # Parallel board planes: focal length and distance are confounded (Zhang's degeneracy). Measured spread 0 deg.
    camera = _camera(False)
    result = calibrate_intrinsics(_render(camera, CHARUCO, 6, seed=15, tilt_deg=0.0), CHARUCO)
    assert any("fronto-parallel" in w for w in result.warnings)
    assert "fronto-parallel" in caplog.text


def test_poor_coverage_warned():
    # Small boards near the centre only: measured coverage 12 % of the 10 x 10 grid.
    camera = _camera(False)
    result = calibrate_intrinsics(_render(camera, CHARUCO, 6, seed=16, fill=0.25, spread=0.1), CHARUCO)
    assert result.coverage < 0.3 and any("cover only" in w for w in result.warnings)


def test_video_input_sampled_every_n(tmp_path):
    camera = _camera(False)
    frames = _render(camera, CHARUCO, 6, seed=17)
    path = tmp_path / "board.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, WH, False)
    for frame in frames:
        writer.write(frame)
    writer.release()
    detections, labels = detect_views(path, CHARUCO, every_n_frames=2)
    assert labels == [f"{path}#0", f"{path}#2", f"{path}#4"] and all(detections)


def test_bad_image_files(tmp_path):
    good = _render(_camera(False), CHARUCO, 1, seed=18)[0]
    ok = tmp_path / "ok.png"
    cv2.imwrite(str(ok), good)
    (tmp_path / "empty.png").write_bytes(b"")
    (tmp_path / "text.png").write_text("not an image")
    (tmp_path / "cut.png").write_bytes(ok.read_bytes()[:200])
    (tmp_path / "fake.mp4").write_text("not a video")
    cv2.imwrite(str(tmp_path / "small.png"), good[:240, :320])
    for name, match in [("empty.png", "empty"), ("text.png", "not a readable image"),
                        ("cut.png", "not a readable image"), ("fake.mp4", "not a readable video")]:
        with pytest.raises(InputError, match=match) as info:
            detect_views([ok, tmp_path / name], CHARUCO)
        assert name in str(info.value)
    with pytest.raises(InputError, match="320x240 but .*ok.png is 800x600"):
        detect_views([ok, tmp_path / "small.png"], CHARUCO)
    with pytest.raises(FileNotFoundError, match="missing.png"):
        detect_views([tmp_path / "missing.png"], CHARUCO)


def test_a_truncated_video_is_refused_naming_it(tmp_path):
    """Videos are read by capture.footage, which counts the frames that decode: a cut file is an error, not a
    calibration from whatever part survived."""
    path = tmp_path / "whole.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, WH, False)
    for k in range(30):
        writer.write(np.full(WH[::-1], 8 * k, np.uint8))
    writer.release()
    cut = tmp_path / "cut.avi"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(InputError, match=r"cut.avi: truncated or damaged: the container says 30 frames"):
        detect_views(cut, CHARUCO)

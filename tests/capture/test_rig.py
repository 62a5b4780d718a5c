"""Rig calibration on synthetic board detections with known truth, named degeneracies and bad inputs."""

from __future__ import annotations

import numpy as np
import pytest

from base.errors import InputError
from capture.calibration.boards import BoardDetection, CharucoBoard, Checkerboard
from capture.calibration.camera_errors import camera_errors, compare_cameras
from capture.calibration.config import CalibrateConfig
from capture.calibration.rig import calibrate_rig
from capture.cameras.group import CameraGroup
from mitori.synthetic.board_views import board_detections, rig_board_poses
from mitori.synthetic.camera_rigs import look_at, ring_rig

BOARD = CharucoBoard(10, 7, 0.1, 0.075)


def _rig_at(azimuths_deg, radius=3.0, height=1.6, image_wh=(1920, 1080), focal=1400.0, eyes=None) -> CameraGroup:
    """Cameras on a circle at the given azimuths (or at ``eyes``), all looking at (0, 0, 1)."""
    if eyes is None:
        az = np.deg2rad(azimuths_deg)
        eyes = np.stack([radius * np.cos(az), radius * np.sin(az), np.full(len(az), height)], 1)
    n = len(eyes)
    K = np.array([[focal, 0, (image_wh[0] - 1) / 2], [0, focal, (image_wh[1] - 1) / 2], [0, 0, 1]])
    return CameraGroup(tuple(f"cam_{i}" for i in range(n)), np.tile(K, (n, 1, 1)),
                       np.tile([-0.12, 0.03, 0, 0, 0], (n, 1)), np.array([look_at(e, (0, 0, 1)) for e in eyes]),
                       np.tile(np.asarray(image_wh, float), (n, 1)))


def _calibrate(rig, n_views, seed, noise=0.5, intrinsics="truth", conf=None, floor=False, **pose_options):
    poses = rig_board_poses(rig, BOARD, n_views, seed=seed, radius_m=0.9, floor_view=floor, **pose_options)
    detections = board_detections(rig, BOARD, poses, noise, seed=seed + 1)
    return calibrate_rig(detections, BOARD, rig if intrinsics == "truth" else intrinsics, conf), poses


@pytest.fixture(scope="module")
def four():
    rig = ring_rig(4, radius_m=3.0, seed=1)
    result, poses = _calibrate(rig, 150, seed=3)
    return rig, result, poses


def test_four_cameras_known_answer(four):
    # The floors: rotation <= 0.05 deg, centre <= 2 mm, scale within 0.1 %, with 0.5 px corner noise and
    # no alignment but the declared world frame (camera 0). Measured: rotation 0.017 deg, centre 0.6 mm,
    # scale error 0.004 %.
    rig, result, _ = four
    err = camera_errors(result.cameras, rig, frame="first_camera")
    assert err.rotation_deg.max() <= 0.05
    assert err.center_mm.max() <= 2.0
    assert abs(err.scale - 1) <= 1e-3
    np.testing.assert_allclose(result.cameras.cam_from_world[0], np.eye(3, 4), atol=1e-12)
    # 0.5 px per axis: the 2D RMS is sqrt(2) * 0.5 = 0.71 px, a little less after the fit absorbs some
    assert 0.6 < result.rms_px < 0.75 and result.outliers == 0
    assert [r.name for r in result.per_camera] == list(rig.names)
    assert all(r.views_used > 20 and r.corners_used > 1000 and 0 < r.coverage <= 1 for r in result.per_camera)


def test_bundle_adjustment_beats_chained_poses(four):
    # Chained pairwise poses (no BA) measured: rotation 0.045 deg, centre 3.3 mm; BA is several times better.
    rig, result, _ = four
    before = camera_errors(result.initial, rig, frame="first_camera")
    after = camera_errors(result.cameras, rig, frame="first_camera")
    assert after.center_mm.max() < 0.5 * before.center_mm.max()


def test_floor_view_declares_the_world(tmp_path):
    # Board view 0 lies on the floor at the world origin: the result is in the true world frame with no
    # alignment at all. The frame rests on one board pose, so it is less certain than camera 0's: measured
    # rotation 0.050 deg, centre 3.6 mm (a 0.05 deg tilt of the frame moves a camera 3 m away by 2.6 mm).
    rig = _rig_at([0, 70, 150, 250], height=2.2)
    result, _ = _calibrate(rig, 120, seed=5, conf=CalibrateConfig(floor_view=0), floor=True)
    numbers = compare_cameras(result.cameras, rig, result.rms_px)
    assert set(numbers) == {"rms_px", "focal_error_pct", "rotation_error_deg", "center_error_mm"}
    assert numbers["rotation_error_deg"] <= 0.1 and numbers["center_error_mm"] <= 5.0
    np.testing.assert_allclose(result.world_from_board[0][:, :3], np.diag([1.0, -1, -1]), atol=1e-9)
    result.save(tmp_path / "calib.toml")
    back = CameraGroup.load(tmp_path / "calib.toml")
    np.testing.assert_allclose(back.cam_from_world, result.cameras.cam_from_world, atol=1e-12)


def test_refined_intrinsics_recover_a_wrong_focal():
    # Start 1 % off in focal length; the joint refinement (with its drift guard) brings it back: measured focal
    # error <= 0.10 %. The principal point is only weakly observable from boards in the middle of the images: it
    # trades against camera rotation (measured 5 px and 0.28 deg off at the same RMS), which is why
    # refine_intrinsics is off by default and single-camera intrinsics come first.
    rig = ring_rig(4, radius_m=3.0, seed=1)
    K = rig.K.copy()
    K[:, :2, :2] *= 1.01
    start = CameraGroup(rig.names, K, rig.dist, rig.cam_from_world, rig.image_wh)
    result, _ = _calibrate(rig, 150, seed=3, intrinsics=start, conf=CalibrateConfig(refine_intrinsics=True))
    err = camera_errors(result.cameras, rig, frame="first_camera")
    assert err.focal_pct.max() < 0.15 and result.rms_px < 0.72
    assert err.principal_px.max() < 10.0  # guarded: no drift beyond the prior's reach


def test_two_cameras_only():
    # Degenerate: a single pair. Measured: rotation 0.006 deg, centre 0.3 mm.
    rig = _rig_at([0, 60])
    result, _ = _calibrate(rig, 80, seed=7)
    err = camera_errors(result.cameras, rig, frame="first_camera")
    assert err.rotation_deg.max() <= 0.05 and err.center_mm.max() <= 2.0


def test_narrow_baseline():
    # Degenerate: two cameras 0.3 m apart looking at the volume from 3 m. The board still fixes the relative
    # pose (it is metric), so the error stays small. Measured: rotation 0.004 deg, centre 0.2 mm.
    eyes = np.array([[3.0, -0.15, 1.6], [3.0, 0.15, 1.6]])
    rig = _rig_at(None, eyes=eyes)
    result, _ = _calibrate(rig, 60, seed=8)
    err = camera_errors(result.cameras, rig, frame="first_camera")
    assert err.rotation_deg.max() <= 0.05 and err.center_mm.max() <= 2.0
    assert abs(np.linalg.norm(result.cameras.centers[1] - result.cameras.centers[0]) - 0.3) < 1e-3


def test_camera_that_never_sees_the_board():
    rig = ring_rig(4, radius_m=3.0, seed=1)
    poses = rig_board_poses(rig, BOARD, 30, seed=9)
    detections = board_detections(rig, BOARD, poses, 0.5, seed=9)
    detections["cam_2"] = [BoardDetection.failed((1920, 1080), "board not in view")] * 30
    with pytest.raises(InputError, match="camera cam_2 never saw the board"):
        calibrate_rig(detections, BOARD, rig)


def test_cameras_sharing_no_views_are_named():
    rig = _rig_at([0, 30, 180, 210])
    poses = rig_board_poses(rig, BOARD, 40, seed=10, radius_m=0.5)
    detections = board_detections(rig, BOARD, poses, 0.5, seed=10)
    with pytest.raises(InputError, match="camera cam_2, cam_3 share no board views with cam_0, cam_1"):
        calibrate_rig(detections, BOARD, rig)


def test_bad_rig_inputs():
    rig = _rig_at([0, 60])
    poses = rig_board_poses(rig, BOARD, 10, seed=11)
    detections = board_detections(rig, BOARD, poses, 0.5, seed=11)
    with pytest.raises(InputError, match="same number of synchronised views"):
        calibrate_rig({"cam_0": detections["cam_0"], "cam_1": detections["cam_1"][:5]}, BOARD, rig)
    with pytest.raises(InputError, match="ChArUco"):
        calibrate_rig(detections, Checkerboard(8, 6, 0.1), rig)  # 8 x 6 inner corners: ambiguous
    with pytest.raises(InputError, match="not for camera cam_1"):
        calibrate_rig(detections, BOARD, rig.subset([0]))
    with pytest.raises(InputError, match="floor_view 99"):
        calibrate_rig(detections, BOARD, rig, CalibrateConfig(floor_view=99))


def test_deterministic_and_solvers_agree():
    rig = _rig_at([0, 60, 120])
    a, _ = _calibrate(rig, 40, seed=12)
    b, _ = _calibrate(rig, 40, seed=12)
    assert np.array_equal(a.cameras.cam_from_world, b.cameras.cam_from_world)
    c, _ = _calibrate(rig, 40, seed=12, conf=CalibrateConfig(ba_solver="scipy", max_iterations=500))
    # the same robust problem (scipy applies soft_l1 per coordinate, schur per corner): measured 0.05 mm apart
    assert np.abs(c.cameras.centers - a.cameras.centers).max() < 5e-4


def test_gross_outliers_are_dropped():
    rig = _rig_at([0, 60, 120])
    poses = rig_board_poses(rig, BOARD, 40, seed=13)
    detections = board_detections(rig, BOARD, poses, 0.5, seed=13)
    rng = np.random.default_rng(13)
    for name in rig.names:
        for k, det in enumerate(detections[name]):
            if det and k % 4 == 0:
                xy = det.xy.copy()
                xy[0] += rng.uniform(20, 40, 2)  # one corner 20-40 px off in every fourth view
                detections[name][k] = BoardDetection(det.ids, xy, det.image_wh)
    result = calibrate_rig(detections, BOARD, rig)
    err = camera_errors(result.cameras, rig, frame="first_camera")
    # 14 of the 19 bad corners are in views two cameras saw (the rest are unused); measured centre error 2.2 mm
    # with these 40 views, as without the outliers
    assert result.outliers >= 10 and err.center_mm.max() < 3.0 and result.rms_px < 0.75

"""Intrinsics you can trust, on the Pose2Sim demo's cam01 corners (vendored): good views kept, a wrong grid
rejected or the fit reported failed, never a diverged fit passed as a camera; the checks on their own."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from capture.calibration.board_detections import load_detections
from capture.calibration.boards import Checkerboard
from capture.calibration.config import CalibrateConfig
from capture.calibration.fit_checks import distortion_fold, fit_failure, fit_warnings
from capture.calibration.intrinsics import calibrate_intrinsics
from capture.cameras.group import load_calibration

DATA = Path(__file__).parents[1] / "data"
BOARD = Checkerboard(4, 7, 0.06)
CONF = CalibrateConfig(board="checkerboard", squares_x=5, squares_y=8, square_m=0.06)
SUBSET = (0, 2, 3, 4, 5, 6)  # views 01, 03, 04, 05, 06, 07: the subset that diverged in the issue


@pytest.fixture(scope="module")
def views():
    return load_detections(DATA / "pose2sim_checkerboard" / "cam01_corners.npz")


@pytest.fixture(scope="module")
def bad_grid():
    return load_detections(DATA / "pose2sim_checkerboard" / "cam01_05_bad_grid.npz")[0]


@pytest.fixture(scope="module")
def qualisys_fx():
    cams = load_calibration(DATA / "pose2sim_qualisys" / "Calib.qca.txt")
    return cams.K[0, 0, 0]  # cam_01: 1681.24 px


def test_all_good_views_kept_and_fx_near_qualisys(views, qualisys_fx):
    result = calibrate_intrinsics(views, BOARD, CONF)
    # measured: fx 1673.9 px (-0.44 % from Qualisys), RMS 0.23 px, all 7 views used
    assert result and result.used.all() and not result.rejected
    assert abs(result.K[0, 0] / qualisys_fx - 1) < 0.005 and result.rms_px < 0.3
    assert {"fx", "cx", "k1"} <= set(result.std) and result.std["fx"] < 5  # measured 2.0 px
    # every view is in the central 54 % of the image height: the principal point is weakly determined
    assert any("principal point" in w and "fix_principal_point" in w for w in result.warnings)


def test_six_view_subset_within_one_percent(views, qualisys_fx):
    result = calibrate_intrinsics([views[i] for i in SUBSET], BOARD, CONF)
    assert result and not result.rejected
    assert abs(result.K[0, 0] / qualisys_fx - 1) < 0.01  # measured -0.58 % (OpenCV alone: 0.21 px, fx 1671)


def test_a_wrong_grid_that_makes_the_fit_diverge(views, bad_grid, qualisys_fx):
    mixed = [views[i] if i != 4 else bad_grid for i in SUBSET]
    # no view may be dropped: the diverged fit (RMS 29 px, fx 18 000 px) is a failed result, not a camera
    strict = calibrate_intrinsics(mixed, BOARD, CONF, min_views=len(mixed))
    assert not strict and "RMS 29" in strict.reason and "max_rms_px" in strict.reason
    # views may be dropped: the one without which the rest fit is the wrong grid (131.8 px against their fit)
    rescued = calibrate_intrinsics(mixed, BOARD, CONF)
    assert rescued and list(rescued.rejected) == [3] and "outlier view" in rescued.rejected[3]
    assert abs(rescued.K[0, 0] / qualisys_fx - 1) < 0.01  # measured -0.47 %


def test_good_views_survive_a_wrong_one(views, bad_grid):
    # the issue: with the wrong grid in, two good views were rejected ("RMS 43.52 px > 25.23 px"); now only it is
    result = calibrate_intrinsics(views[:4] + [bad_grid] + views[5:], BOARD, CONF)
    assert result and list(result.rejected) == [4] and result.rms_px < 0.3


def test_checks_on_their_own():
    K = np.array([[1675.0, 0, 544], [0, 1675.0, 960], [0, 0, 1]])
    wh = (1088, 1920)
    assert fit_failure(K, np.array([-0.05, 0.1, 0, 0, 0.1]), False, wh, 0.2, {}, CONF) == ""
    diverged = np.array([[196800.0, 0, 544], [0, 196800.0, 960], [0, 0, 1]])
    assert "implausible focal length fx" in fit_failure(diverged, np.zeros(5), False, wh, 0.5, {}, CONF)
    assert "undetermined" in fit_failure(K, np.zeros(5), False, wh, 0.2, {"fx": 200.0}, CONF)
    # r_d = r (1 - 0.5 r^2) peaks at r = 0.816, r_d = 0.544, inside the corner radius 0.66: it folds
    assert distortion_fold(K, np.array([-0.5, 0, 0, 0, 0]), False, wh) == pytest.approx(0.544 / 0.6576, abs=0.01)
    assert "folds back" in fit_failure(K, np.array([-0.5, 0, 0, 0, 0]), False, wh, 0.2, {}, CONF)
    assert distortion_fold(K, np.array([0.1, -0.05, 0.01, 0.0]), True, wh) is None  # a mild fisheye
    spread = np.array([[0, 0], [1087, 1919]], float)
    assert fit_warnings(K, spread, wh, {"cx": 1.0}, CONF) == []
    assert "standard deviation is 9.0 px" in fit_warnings(K, spread, wh, {"cy": 9.0}, CONF)[0]
    assert fit_warnings(K, spread[:, ::-1] * 0.5, wh, {}, CONF.model_copy(update={"fix_principal_point": True})) == []

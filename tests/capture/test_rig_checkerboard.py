"""Rig calibration from rendered views of an odd x even checkerboard (known extrinsics), and the refusal of an
ambiguous one before anything is read."""

from __future__ import annotations

import numpy as np
import pytest

from base.errors import InputError
from capture.calibration.boards import Checkerboard
from capture.calibration.camera_errors import camera_errors
from capture.calibration.config import CalibrateConfig
from capture.calibration.rig import calibrate_rig
from capture.cameras.group import CameraGroup
from mitori.synthetic.board_views import render_charuco_views
from mitori.synthetic.camera_rigs import look_at

BOARD = Checkerboard(5, 4, 0.08)  # 5 x 4 inner corners: a half turn swaps the colours, ids are physical


def _rig(azimuths_deg, radius=2.5, height=1.4, image_wh=(640, 480), focal=520.0) -> CameraGroup:
    az = np.deg2rad(azimuths_deg)
    eyes = np.stack([radius * np.cos(az), radius * np.sin(az), np.full(len(az), height)], 1)
    n = len(eyes)
    K = np.array([[focal, 0, 322.4], [0, focal * 1.002, 237.1], [0, 0, 1]])
    return CameraGroup(tuple(f"cam_{i}" for i in range(n)), np.tile(K, (n, 1, 1)),
                       np.tile([-0.12, 0.03, 0, 0, 0], (n, 1)), np.array([look_at(e, (0, 0, 1)) for e in eyes]),
                       np.tile(np.asarray(image_wh, float), (n, 1)))


@pytest.fixture(scope="module")
def rig_and_result():
    rig = _rig([-40, 0, 40])
    views = render_charuco_views(rig, BOARD, 14, seed=5, blur=0.7, noise=2.0, floor_view=False, radius_m=0.4,
                                 tilt_deg=20)
    return rig, calibrate_rig(views.images, BOARD, rig, CalibrateConfig(board="checkerboard"))


def test_checkerboard_rig_known_extrinsics(rig_and_result):
    rig, result = rig_and_result
    err = camera_errors(result.cameras, rig, frame="first_camera")
    # 3 cameras 40 deg apart, 640 x 480, 14 rendered views (blur 0.7 px, noise 2 grey levels), true intrinsics.
    # Measured: rotation 0.037 deg, centre 1.7 mm, scale 0.005 %, RMS 0.15 px; each camera's corner ids must be
    # the physical ones for this (a half turn in one camera would put its board 0.3 m away)
    assert err.rotation_deg.max() < 0.1
    assert err.center_mm.max() < 4.0
    assert abs(err.scale - 1) < 2e-3
    assert result.rms_px < 0.3 and min(r.views_used for r in result.per_camera) >= 8


def test_ambiguous_checkerboard_refused_before_reading(tmp_path):
    missing = {"a": [tmp_path / "nothing.png"], "b": [tmp_path / "nothing.png"]}
    with pytest.raises(InputError, match="odd x even"):
        calibrate_rig(missing, Checkerboard(6, 4, 0.05))  # refused before the (missing) images are read

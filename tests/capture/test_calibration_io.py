"""Anipose/Pose2Sim calibration TOML: round trip, Pose2Sim 4-coefficient files, order, and bad files."""

from __future__ import annotations

import numpy as np
import pytest
from rigs import make_rig

from base.errors import ConfigError
from capture.cameras.group import CameraGroup, load_calibration

POSE2SIM = """
[int_cam01_img]
name = "int_cam01_img"
size = [ 1088.0, 1920.0]
matrix = [ [ 1676.3, 0.0, 543.2], [ 0.0, 1674.6, 962.9], [ 0.0, 0.0, 1.0]]
distortions = [ -0.0423, 0.0637, 0.0012, -0.0004]
rotation = [ 1.6651, 1.2251, -0.7587]
translation = [ 0.5163, 0.3543, 3.6578]
fisheye = false

[metadata]
adjusted = false
error = 0.0
"""


@pytest.mark.parametrize("fisheye", [False, True])
def test_round_trip(tmp_path, fisheye):
    rig = make_rig(3, seed=4, fisheye=fisheye)
    rig.save(tmp_path / "calib.toml", {"error": 0.4})
    back = CameraGroup.load(tmp_path / "calib.toml")
    assert back.names == rig.names and back.fisheye == fisheye
    for attr in ("K", "dist", "cam_from_world", "image_wh"):
        np.testing.assert_allclose(getattr(back, attr), getattr(rig, attr), atol=1e-12)


def test_pose2sim_four_coefficients(tmp_path):
    path = tmp_path / "Calib.toml"
    path.write_text(POSE2SIM)
    cams = load_calibration(path)
    np.testing.assert_allclose(cams.dist[0], [-0.0423, 0.0637, 0.0012, -0.0004, 0.0])
    np.testing.assert_allclose(cams.image_wh[0], [1088, 1920])
    assert cams.names == ("int_cam01_img",) and not cams.fisheye
    # rotation is a Rodrigues vector world -> camera: its angle is the vector norm
    R = cams.R[0]
    angle = np.arccos((np.trace(R) - 1) / 2)
    assert angle == pytest.approx(np.linalg.norm([1.6651, 1.2251, -0.7587]), abs=1e-9)


def test_camera_order_is_file_order(tmp_path):
    rig = make_rig(12, seed=5)
    rig.save(tmp_path / "c.toml")
    text = (tmp_path / "c.toml").read_text()
    assert text.index("[cam_10]") > text.index("[cam_9]")
    assert CameraGroup.load(tmp_path / "c.toml").names == tuple(f"cam_{i}" for i in range(12))


def _write(tmp_path, text):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("edit, message", [
    (lambda s: s.replace('matrix = [ [ 1676.3, 0.0, 543.2], [ 0.0, 1674.6, 962.9], [ 0.0, 0.0, 1.0]]\n', ""),
     r"\[int_cam01_img\] is missing key 'matrix'"),
    (lambda s: s.replace("[ 0.0, 0.0, 1.0]]", "]"), r"\[int_cam01_img\]\.matrix must have shape \(3, 3\)"),
    (lambda s: s.replace("0.5163", '"half"'), r"\[int_cam01_img\]\.translation must be numbers"),
    (lambda s: s.replace("-0.0004]", "-0.0004, 0.1, 0.2]"), r"distortions must have 4 or 5 values"),
    (lambda s: s.replace("fisheye = false", "fisheye = true").replace(", -0.0004]", "]"), r"4 values \(k1\.\.k4\)"),
    (lambda s: s.replace("1676.3", "nan"), "NaN"),
    (lambda s: s.replace("size = [ 1088.0", "size = [ -1088.0"), "must be positive"),
    (lambda s: s[: len(s) // 2], "not a valid TOML file"),
    (lambda s: "", "no camera tables"),
    (lambda s: "cameras = 3\n" + s, "not a camera table"),
])
def test_bad_files_name_file_and_key(tmp_path, edit, message):
    path = _write(tmp_path, edit(POSE2SIM))
    with pytest.raises(ConfigError, match=message) as info:
        load_calibration(path)
    assert str(path) in str(info.value) and info.value.exit_code == 2


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="calibration file not found"):
        load_calibration(tmp_path / "nope.toml")


def test_save_is_atomic_and_leaves_no_temp(tmp_path):
    rig = make_rig(2)
    rig.save(tmp_path / "c.toml")
    rig.save(tmp_path / "c.toml")
    assert [p.name for p in tmp_path.iterdir()] == ["c.toml"]

"""Qualisys .qca calibration files: equal to Pose2Sim's conversion of the demo file, and bad files."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from base.errors import ConfigError
from capture.cameras.group import CameraGroup, load_calibration, load_qualisys
from capture.cameras.qualisys import is_qualisys_path

DATA = Path(__file__).parents[1] / "data" / "pose2sim_qualisys"
QCA = DATA / "Calib.qca.txt"
TOML = DATA / "Calib_qualisys.toml"


def test_equals_pose2sim_conversion():
    ours, theirs = load_qualisys(QCA, distortion="pose2sim"), load_calibration(TOML)
    assert ours.names == theirs.names == ("cam_01", "cam_02", "cam_03", "cam_04")
    # measured: K 0, rotation 4e-16 (as matrices), translation 6e-16
    np.testing.assert_allclose(ours.K, theirs.K, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours.R, theirs.R, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours.t, theirs.t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours.dist, theirs.dist, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(ours.image_wh, [[1088, 1920]] * 4)


def test_raw_distortion_is_the_default():
    raw, divided = load_qualisys(QCA), load_qualisys(QCA, distortion="pose2sim")
    np.testing.assert_allclose(raw.dist[0], [-0.046183, 0.139983, 0.000608, 0.00069, 0.0], atol=0)
    np.testing.assert_allclose(raw.dist[:, :4], 64 * divided.dist[:, :4], rtol=1e-12)
    np.testing.assert_array_equal(raw.cam_from_world, divided.cam_from_world)


def test_any_calibration_path_reads_qca(tmp_path):
    assert is_qualisys_path("a/Calib.qca.txt") and is_qualisys_path("X.QCA") and not is_qualisys_path("c.toml")
    (tmp_path / "lab.qca").write_bytes(QCA.read_bytes())
    for cams in (load_calibration(QCA), CameraGroup.load(tmp_path / "lab.qca")):
        np.testing.assert_array_equal(cams.K, load_qualisys(QCA).K)


def test_geometry_is_opencv_and_metric():
    cams = load_qualisys(QCA)
    # camera centres are the file's x, y, z (mm) in metres; cam_01 is at (1460.2, -1909.2, 1896.5) mm
    np.testing.assert_allclose(cams.centers[0], [1.4602323709212087, -1.9091590482454608, 1.8965058524092062],
                               atol=1e-12)
    # the subject stands near the lab origin, z up: a point 1 m above it is in front of every camera (z > 0)
    # and inside every portrait image
    xy = cams.project(np.array([0.0, 0.0, 1.0]))
    assert np.all(cams.to_camera(np.array([0.0, 0.0, 1.0]))[:, 2] > 2.0)
    assert np.all((xy > 0) & (xy < cams.image_wh))


def _edit(tmp_path, pattern: str, replacement: str, count: int = 0, name: str = "bad.qca.txt") -> Path:
    text, n = re.subn(pattern, replacement, QCA.read_text(), count=count)
    assert n, pattern
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("pattern, replacement, message", [
    (r'focalLengthU="107599.671875"', 'focalLengthU="1681.2"', "must be sub-pixels"),
    (r'centerPointU="34110.316406"', 'centerPointU="-900"', "outside the 1088 x 1920"),
    (r'x="1460.2323709212087" y="-1909.1590482454608" z="1896.5058524092062"', 'x="1.46" y="-1.90" z="1.89"',
     None),  # one camera in metres is not detectable (it still reads); every camera in metres is (below)
    (r'r11="0.5536380477336265"', 'r11="0.9"', "not a rotation"),
    (r' radialDistortion2="0.139983"', "", "missing attribute 'radialDistortion2'"),
    (r'focalLengthV="107588.828125"', 'focalLengthV="abc"', "expected a number, got 'abc'"),
    (r'focalLengthV="107588.828125"', 'focalLengthV="nan"', "expected a finite number"),
    (r'<fov_video bottom="1919" left="0" right="1087" top="0"/>', "", "<fov_video>: missing element"),
    (r'serial="cam_02"', 'serial="cam_01"', "serials must be unique"),
    (r' serial="cam_03"', "", "missing 'serial'"),
])
def test_bad_camera_is_one_clear_error(tmp_path, pattern, replacement, message):
    path = _edit(tmp_path, pattern, replacement, count=1)
    if message is None:
        load_qualisys(path)
        return
    with pytest.raises(ConfigError, match=re.escape(message)) as info:
        load_qualisys(path)
    assert str(path) in str(info.value)


def test_millimetres_are_checked(tmp_path):
    text = re.sub(r' (x|y|z)="(-?[0-9.]+)"', lambda m: f' {m[1]}="{float(m[2]) / 1000}"', QCA.read_text())
    (tmp_path / "m.qca").write_text(text)
    with pytest.raises(ConfigError, match="must be millimetres"):
        load_qualisys(tmp_path / "m.qca")


@pytest.mark.parametrize("text, message", [
    ("", "not a valid Qualisys XML file"),
    (QCA.read_text()[:2000], "not a valid Qualisys XML file, truncated"),
    ("[cam_1]\nname = 'x'\n", "not a valid Qualisys XML file"),
    ("<calibration><cameras/></calibration>", "no <camera> elements"),
    ("<config/>", "expected a Qualisys <calibration> root element"),
])
def test_bad_file_is_one_clear_error(tmp_path, text, message):
    path = tmp_path / "x.qca.txt"
    path.write_text(text)
    with pytest.raises(ConfigError, match=re.escape(message)) as info:
        load_calibration(path)
    assert str(path) in str(info.value) and info.value.exit_code == 2


def test_inactive_cameras_are_skipped_with_a_warning(tmp_path, caplog):
    path = _edit(tmp_path, r'active="1"( [^>]*serial="cam_02")', r'active="0"\1', count=1)
    assert load_qualisys(path).names == ("cam_01", "cam_03", "cam_04")
    assert "inactive cameras ['cam_02']" in caplog.text


def test_missing_file_and_bad_option(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.qca"):
        load_qualisys(tmp_path / "nope.qca")
    with pytest.raises(ConfigError, match="distortion"):
        load_qualisys(QCA, distortion="divided")


def test_triangulate_command_takes_a_qca(tmp_path):
    """``mitori triangulate --calibration Calib.qca.txt`` end to end, on joints projected with the file's cameras."""
    from capture.keypoints.tracks2d import save_tracks_npz
    from mitori.cli import main
    from mitori.synthetic import batting_swing, body_proportions, observe
    from triangulate.motion import load_motion_npz

    cams = load_qualisys(QCA)
    swing = batting_swing(body_proportions(1.75), seed=0)
    save_tracks_npz(observe(cams, swing, noise_px=0.0), tmp_path / "tracks.npz")
    assert main(["triangulate", "--calibration", str(QCA), "--keypoints", str(tmp_path / "tracks.npz"),
                 "-o", str(tmp_path / "swing.npz")]) == 0
    xyz = load_motion_npz(tmp_path / "swing.npz").xyz
    seen = np.isfinite(xyz).all(-1)
    assert seen.mean() > 0.99                                         # measured: 1.0
    assert np.abs(xyz[seen] - swing.xyz[seen]).max() < 1e-9           # measured: 5e-15 m (noise-free)


def test_triangulate_command_rejects_a_bad_qca(tmp_path, capsys):
    from mitori.cli import main

    path = tmp_path / "lab.qca.txt"
    path.write_text(QCA.read_text()[:3000])
    assert main(["triangulate", "--calibration", str(path), "--keypoints", str(tmp_path), "-o",
                 str(tmp_path / "out.npz")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0] and "truncated" in err[0]
    assert not (tmp_path / "out.npz").exists()

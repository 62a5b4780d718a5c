"""Motion files: TRC / CSV / C3D / HDF5 / NPZ round trips, explicit units and axes, and damaged files."""

from __future__ import annotations

import numpy as np
import pytest

from base.errors import InputError
from base.joints import COCO17
from triangulate import Motion3D
from triangulate.formats import read_motion, write_motion

SUFFIXES = [".trc", ".csv", ".c3d", ".h5", ".npz"]


@pytest.fixture
def motion(rng):
    xyz = rng.normal(0, 0.5, (25, 17, 3)) + [0, 0, 1]
    xyz[3, 4] = np.nan
    xyz[7, :2] = np.nan
    return Motion3D(xyz, COCO17, 59.94, "swing_01")


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_round_trip(tmp_path, motion, suffix):
    path = write_motion(motion, tmp_path / f"m{suffix}")
    back = read_motion(path)
    assert back.joint_names == COCO17 and back.fps == 59.94
    np.testing.assert_array_equal(np.isnan(back.xyz), np.isnan(motion.xyz))
    # C3D stores float32 millimetres: ~1e-7 m for metre-sized values; the others are exact
    np.testing.assert_allclose(back.xyz, motion.xyz, atol=2e-7 if suffix == ".c3d" else 0, rtol=0)
    assert [p.name for p in tmp_path.iterdir()] == [f"m{suffix}"]


def test_trc_is_y_up_metres(tmp_path):
    m = Motion3D(np.array([[[0.1, 0.2, 1.5]]]), ("nose",), 100.0, "m")
    write_motion(m, tmp_path / "m.trc")
    lines = (tmp_path / "m.trc").read_text().splitlines()
    assert lines[2].split("\t")[4] == "m"
    # ours (x, y, z) z up -> OpenSim (x, z, -y) y up
    np.testing.assert_allclose([float(v) for v in lines[6].split("\t")[2:5]], [0.1, 1.5, -0.2])
    write_motion(m, tmp_path / "raw.trc", y_up=False)
    np.testing.assert_allclose(read_motion(tmp_path / "raw.trc", y_up=False).xyz, m.xyz)


def test_trc_in_millimetres(tmp_path):
    text = ("PathFileType\t4\t(X/Y/Z)\tx.trc\n"
            "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n"
            "50\t50\t2\t2\tmm\t50\t1\t2\nFrame#\tTime\tLShoulder\t\t\tRShoulder\t\t\n\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n\n"
            "1\t0\t100\t1400\t-50\t-100\t1400\t-50\n2\t0.02\t110\t1400\t-50\n")
    (tmp_path / "x.trc").write_text(text)
    m = read_motion(tmp_path / "x.trc")
    assert m.joint_names == ("LShoulder", "RShoulder") and m.fps == 50
    np.testing.assert_allclose(m.xyz[0], [[0.1, 0.05, 1.4], [-0.1, 0.05, 1.4]])
    assert np.isnan(m.xyz[1, 1]).all()  # a short row: the trailing marker is missing


@pytest.mark.parametrize("suffix, content, message", [
    (".trc", "", "not a TRC file"),
    (".trc", "PathFileType\t4\nDataRate\tNumMarkers\nabc\tdef\nF\tT\n\n", "DataRate/NumMarkers/Units"),
    (".csv", "", "not a mitori motion CSV"),
    (".csv", "frame,time_s,a_x_m,a_y_m\n0,0,1,2\n", "<joint>_x_m"),
    (".csv", "frame,time_s,a_x_m,a_y_m,a_z_m\n0,0,1,2,3\n1,0.1,1,2\n", "row 3 has 4 cells"),
    (".csv", "frame,time_s,a_x_m,a_y_m,a_z_m\n0,0,1,2,x\n1,0.1,1,2,3\n", "non-numeric"),
    (".csv", "frame,time_s,a_x_m,a_y_m,a_z_m\n0,0,1,2,3\n", "at least 2 rows"),
    (".c3d", "not a c3d", "not a readable C3D file"),
    (".h5", "junk", "not a readable HDF5 file"),
    (".npz", "junk", "not a readable .npz archive"),
    (".xyz", "junk", "unknown motion file type"),
])
def test_damaged_files(tmp_path, suffix, content, message):
    path = tmp_path / f"bad{suffix}"
    path.write_text(content)
    with pytest.raises(InputError, match=message) as info:
        read_motion(path)
    assert str(path) in str(info.value)


def test_truncated_binary_files(tmp_path, motion):
    for suffix in (".c3d", ".h5"):
        path = write_motion(motion, tmp_path / f"m{suffix}")
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 3])
        with pytest.raises(InputError, match=str(path)):
            read_motion(path)


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError):
        read_motion(tmp_path / "none.trc")


def test_motion_quality_is_read_per_joint_and_per_camera_arrays_averaged(tmp_path, motion):
    from triangulate.formats import read_motion_quality
    from triangulate.formats_h5 import write_motion_h5
    from triangulate.motion import save_motion_npz

    f, j = motion.xyz.shape[:2]
    per_cam = np.stack([np.full((f, j), 1.0), np.full((f, j), 3.0), np.full((f, j), np.nan)])
    per_cam[:, 0, 0] = np.nan                                   # no camera saw joint 0 in frame 0
    arrays = {"cameras_used": np.full((f, j), 2), "reproj_error_px": per_cam, "uncertainty_mm": np.ones((f, j))}
    save_motion_npz(motion, tmp_path / "m.npz", **arrays)
    write_motion_h5(motion, tmp_path / "m.h5", **arrays)
    for path in (tmp_path / "m.npz", tmp_path / "m.h5"):
        q = read_motion_quality(path, motion)
        assert sorted(q) == ["cameras_used", "reproj_error_px", "uncertainty_mm"]
        assert all(v.shape == (f, j) for v in q.values())
        assert q["reproj_error_px"][1, 1] == 2.0 and np.isnan(q["reproj_error_px"][0, 0])   # mean of 1 and 3
    assert read_motion_quality(write_motion(motion, tmp_path / "m.trc"), motion) == {}


@pytest.mark.parametrize("bad", [np.ones((3, 17)), np.array(["a"] * 17), np.ones((2, 2, 25, 17))])
def test_malformed_motion_quality_names_the_file_and_the_array(tmp_path, motion, bad):
    from triangulate.formats import read_motion_quality
    from triangulate.motion import save_motion_npz

    save_motion_npz(motion, tmp_path / "m.npz", uncertainty_mm=bad)
    with pytest.raises(InputError, match=r"m\.npz.*'uncertainty_mm'"):
        read_motion_quality(tmp_path / "m.npz", motion)

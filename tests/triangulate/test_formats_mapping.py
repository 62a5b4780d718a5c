"""Joint maps: marker files (TRC, C3D) with arbitrary names onto joint centres, round trips against the body's own
forward kinematics, the shipped Pose2Sim map on a real excerpt, and clear errors for bad maps."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from base.errors import ConfigError, InputError
from base.joints import COCO17, LIMB_JOINTS
from triangulate import Motion3D
from triangulate.formats import read_trc, trc_text, write_motion
from triangulate.formats_import import import_motion
from triangulate.formats_mapping import JointMap, apply_joint_map

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests" / "data" / "mocap"
#: Vicon-like marker names of the joints that are one marker.
SINGLE = {"left_shoulder": "LSHO", "right_shoulder": "RSHO", "left_elbow": "LELB", "right_elbow": "RELB",
          "left_wrist": "LWRA", "right_wrist": "RWRA", "left_hip": "LHJC", "right_hip": "RHJC",
          "left_ankle": "LANK", "right_ankle": "RANK"}
MAP_TOML = """
[joints]
left_shoulder = "LSHO"
right_shoulder = "RSHO"
left_elbow = "LELB"
right_elbow = "RELB"
left_wrist = "LWRA"
right_wrist = "RWRA"
left_hip = "LHJC"
right_hip = "RHJC"
left_ankle = "LANK"
right_ankle = "RANK"
left_knee = ["LKNE", "LKNM"]            # lateral and medial knee: the centre is their mean
right_knee = ["RKNE", "RKNM"]
pelvis = ["LHJC", "RHJC", "SACR"]
"""


def _truth() -> Motion3D:
    from mitori.synthetic import body_proportions
    from mitori.synthetic.broadcast import jumping_jack

    return jumping_jack(body_proportions(1.72), duration_s=0.5)          # z up, metres, forward kinematics


def _markers(truth: Motion3D) -> Motion3D:
    """Markers of ``truth``: the joints as single markers, each knee as lateral and medial markers 5 cm either side
    of its centre along the hip axis, a sacrum marker, and a stray marker no map names."""
    j = {n: truth.joint(n) for n in COCO17}
    across = j["left_hip"] - j["right_hip"]
    across /= np.linalg.norm(across, axis=-1, keepdims=True)
    sacrum = (j["left_hip"] + j["right_hip"]) / 2            # so the pelvis, mean of both hips and it, is there too
    pts = {m: j[n] for n, m in SINGLE.items()}
    pts |= {"LKNE": j["left_knee"] + 0.05 * across, "LKNM": j["left_knee"] - 0.05 * across,
            "RKNE": j["right_knee"] - 0.05 * across, "RKNM": j["right_knee"] + 0.05 * across,
            "SACR": sacrum, "T10": np.full_like(sacrum, 1.3)}
    return Motion3D(np.stack(list(pts.values()), axis=1), tuple(pts), truth.fps, "take")


def _check(motion: Motion3D, truth: Motion3D, atol: float) -> None:
    for name in LIMB_JOINTS:
        np.testing.assert_allclose(motion.joint(name), truth.joint(name), atol=atol, err_msg=name)
    pelvis = (truth.joint("left_hip") + truth.joint("right_hip")) / 2
    np.testing.assert_allclose(motion.joint("pelvis"), pelvis, atol=atol)


def test_trc_in_millimetres_y_up_round_trip(tmp_path):
    truth = _truth()
    markers = _markers(truth)
    in_mm = Motion3D(markers.xyz * 1000.0, markers.joint_names, markers.fps, "take")
    text = trc_text(in_mm, "take.trc").replace(f"\t{len(markers.joint_names)}\tm\t",
                                               f"\t{len(markers.joint_names)}\tmm\t", 1)
    (tmp_path / "take.trc").write_text(text)
    (tmp_path / "map.toml").write_text(MAP_TOML)
    motion, report = import_motion(tmp_path / "take.trc", joint_map=JointMap.load(tmp_path / "map.toml"))
    assert (report["units"], report["units_from"], report["up"], report["up_from"]) == ("mm", "file", "y",
                                                                                       "detected")
    assert motion.joint_names == LIMB_JOINTS + ("pelvis",) and report["dropped"] == ["T10"]
    assert report["joints_from"]["left_knee"] == ["LKNE", "LKNM"]
    _check(motion, truth, atol=1e-12)          # float repr in the file: exact but for the mm <-> m rounding


def test_c3d_round_trip(tmp_path):
    truth = _truth()
    write_motion(_markers(truth), tmp_path / "take.c3d")
    (tmp_path / "map.toml").write_text(MAP_TOML)
    motion, report = import_motion(tmp_path / "take.c3d", joint_map=JointMap.load(tmp_path / "map.toml"))
    assert report["up"] == "z" and report["units_from"] == "file"
    _check(motion, truth, atol=2e-7)           # C3D stores float32 millimetres: ~1e-7 m


def test_pose2sim_trc_with_the_shipped_map():
    joint_map = JointMap.load(ROOT / "configs" / "joint_map_pose2sim_trc.toml")
    motion, report = import_motion(DATA / "pose2sim_balancing_20.trc", joint_map=joint_map)
    plain = read_trc(DATA / "pose2sim_balancing_20.trc")                       # the OpenSim y-up reading
    assert report["up_from"] == "given" and motion.n_frames == 20 and motion.fps == 60.0
    np.testing.assert_allclose(motion.joint("left_knee"), plain.joint("LKnee"), atol=1e-15)
    np.testing.assert_allclose(motion.joint("pelvis"), (plain.joint("LHip") + plain.joint("RHip")) / 2, atol=1e-15)
    assert {"neck", "head_top", "nose", "left_big_toe", "right_heel"} <= set(motion.joint_names)
    detected, how = import_motion(DATA / "pose2sim_balancing_20.trc")          # no map: names and y up detected
    assert how["up_from"] == "detected" and how["up"] == "y"
    np.testing.assert_allclose(detected.joint("left_knee"), motion.joint("left_knee"))


def test_a_mapped_joint_is_nan_where_any_marker_is():
    xyz = np.arange(4 * 3 * 3, dtype=float).reshape(4, 3, 3)
    xyz[2, 1] = np.nan
    motion, _ = apply_joint_map(Motion3D(xyz, ("A", "B", "C"), 30.0), JointMap({"left_knee": ("A", "B")}))
    assert motion.joint_names == ("left_knee",)
    assert np.isnan(motion.joint("left_knee")[2]).all() and np.isfinite(motion.joint("left_knee")[[0, 1, 3]]).all()


@pytest.mark.parametrize("text, error, needle", [
    ("[joints]\nleft_knee = 3\n", ConfigError, "joints.left_knee"),
    ("[joints]\nleft_knee = [\"A\", \"A\"]\n", ConfigError, "'left_knee' lists a marker twice"),
    ("[joint]\nleft_knee = \"A\"\n", ConfigError, "joint"),
    ("up = \"q\"\n", ConfigError, "up"),
    ("[joints\n", ConfigError, "not a valid TOML file"),
    ("[joints]\nleft_knee = []\n", ConfigError, "must not be empty"),
])
def test_bad_maps_name_the_file_and_key(tmp_path, text, error, needle):
    (tmp_path / "map.toml").write_text(text)
    with pytest.raises(error) as info:
        JointMap.load(tmp_path / "map.toml")
    assert "map.toml" in str(info.value) and needle in str(info.value), str(info.value)


def test_a_map_naming_markers_the_file_lacks(tmp_path):
    write_motion(_markers(_truth()), tmp_path / "take.c3d")
    with pytest.raises(InputError, match=r"names markers take.c3d does not have: \['LKNX'\]"):
        import_motion(tmp_path / "take.c3d", joint_map=JointMap({"left_knee": ("LKNE", "LKNX")}, origin="m.toml"))

"""Keypoint readers on small files written here: OpenPose, COCO-style, DeepLabCut CSV/H5, plain CSV/NPZ."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from base.errors import InputError
from base.joints import COCO17
from capture.keypoints import (
    BODY_25,
    BODY_25B,
    COCO_18,
    HALPE_26,
    canonical_name,
    get_layout,
    read_coco,
    read_deeplabcut,
    read_openpose,
    read_plain_csv,
    read_plain_npz,
    read_tracks,
)


def _person(layout, rng, conf=0.9):
    rows = np.column_stack([rng.uniform(0, 1000, (layout.size, 2)), np.full(layout.size, conf)])
    return rows


def _write_openpose(folder, frames: dict, prefix="clip"):
    folder.mkdir(parents=True, exist_ok=True)
    for number, people in frames.items():
        doc = {"version": 1.3, "people": [{"pose_keypoints_2d": p.ravel().tolist()} for p in people]}
        (folder / f"{prefix}_{number:012d}_keypoints.json").write_text(json.dumps(doc))


def test_openpose_numeric_order_gaps_layout_and_zero_confidence(tmp_path, rng):
    people = {k: [_person(BODY_25, rng)] for k in (0, 1, 2, 9, 10)}   # frames 3-8 missing; 10 after 9
    people[2][0][4] = [0, 0, 0]                                          # right wrist undetected
    people[9] = []                                                       # nobody detected
    _write_openpose(tmp_path / "cam_0", people)
    det = read_openpose(tmp_path / "cam_0")
    assert det.frames.tolist() == [0, 1, 2, 9, 10]
    assert det.joint_names[:17] == COCO17 and "neck" in det.joint_names and "pelvis" in det.joint_names
    rw = det.joint_names.index("right_wrist")
    np.testing.assert_allclose(det.xy[1, 0, rw], people[1][0][BODY_25.joints.index("right_wrist"), :2])
    assert np.isnan(det.xy[2, 0, rw]).all() and det.score[2, 0, rw] == 0
    assert np.isnan(det.xy[3]).all()
    tracks = read_tracks([tmp_path / "cam_0"], fps=50.0, layout="BODY_25")  # random points: no layout by data
    assert tracks.xy.shape == (1, 11, len(det.joint_names), 2) and np.isnan(tracks.xy[0, 3:9]).all()


@pytest.mark.parametrize("layout", [BODY_25B, COCO_18])
def test_openpose_named_layouts(tmp_path, rng, layout):
    person = _person(layout, rng)
    _write_openpose(tmp_path / "c", {0: [person]})
    det = read_openpose(tmp_path / "c", layout=layout.name.lower().replace("_", ""))
    for name in ("left_shoulder", "right_knee", "nose"):
        np.testing.assert_allclose(det.xy[0, 0, det.joint_names.index(name)], person[layout.joints.index(name), :2])


@pytest.mark.parametrize("content, message", [
    ('{"people": [{"pose_keypoints_2d": [1, 2, 0.5', "not a valid JSON"),
    ('{"people": [{"pose_keypoints_2d": [1, 2, 0.5, 3]}]}', "triples"),
    ('{"people": [{"pose_keypoints_2d": [1, 2, 0.5]}]}', "no known layout has 1"),
    ('{"people": [{"pose_keypoints_2d": ["a", 2, 0.5]}]}', "numbers"),
    ('{"persons": []}', "'people' list"),
    ('[]', "'people' list"),
])
def test_openpose_malformed_names_the_file(tmp_path, content, message):
    (tmp_path / "c").mkdir()
    path = tmp_path / "c" / "x_000000000003_keypoints.json"
    path.write_text(content)
    with pytest.raises(InputError, match=message) as err:
        read_openpose(tmp_path / "c")
    assert str(path) in str(err.value)


def test_openpose_wrong_layout_and_empty_folder(tmp_path, rng):
    _write_openpose(tmp_path / "c", {0: [_person(BODY_25, rng)]})
    with pytest.raises(InputError, match="layout COCO_18 has 18 keypoints"):
        read_openpose(tmp_path / "c", layout="COCO_18")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no .json"):
        read_openpose(tmp_path / "empty")
    with pytest.raises(FileNotFoundError):
        read_openpose(tmp_path / "absent")


def test_coco_results_and_dataset(tmp_path, rng):
    a, b = _person(HALPE_26, rng), _person(HALPE_26, rng, conf=0.4)
    results = [{"image_id": "3.jpg", "category_id": 1, "keypoints": a.ravel().tolist(), "score": 2.1},
               {"image_id": "3.jpg", "category_id": 1, "keypoints": b.ravel().tolist(), "score": 1.0},
               {"image_id": "1.jpg", "category_id": 1, "keypoints": a.ravel().tolist(), "score": 2.0}]
    (tmp_path / "r.json").write_text(json.dumps(results))
    det = read_coco(tmp_path / "r.json")
    assert det.frames.tolist() == [1, 3] and det.xy.shape[1] == 2 and "head_top" in det.joint_names
    np.testing.assert_allclose(det.score[1, 1, 0], 0.4)
    flags = _person(get_layout("COCO_17"), rng)
    flags[:, 2] = 2
    flags[5, 2] = 0
    doc = {"images": [{"id": 7, "file_name": "frame_0012.png"}],
           "annotations": [{"image_id": 7, "keypoints": flags.ravel().tolist()}]}
    (tmp_path / "d.json").write_text(json.dumps(doc))
    det = read_coco(tmp_path / "d.json")
    assert det.frames.tolist() == [7] and det.score[0, 0, 0] == 1.0 and np.isnan(det.xy[0, 0, 5]).all()
    (tmp_path / "bad.json").write_text('[{"image_id": 1}]')
    with pytest.raises(InputError, match="entry 0"):
        read_coco(tmp_path / "bad.json")


def _dlc_columns(parts, individuals=None):
    cols = []
    for ind in individuals or [None]:
        for p in parts:
            for c in ("x", "y", "likelihood"):
                cols.append(("DLC_resnet50", ind, p, c) if ind else ("DLC_resnet50", p, c))
    return cols


def test_deeplabcut_csv_single_and_multi_animal(tmp_path, rng):
    parts = ["LShoulder", "RShoulder", "nose"]
    values = rng.uniform(0, 500, (4, 9))
    values[:, 2::3] = 0.9
    values[2, 8] = 0.0                       # zero likelihood -> missing
    cols = _dlc_columns(parts)
    lines = ["scorer," + ",".join(c[0] for c in cols), "bodyparts," + ",".join(c[1] for c in cols),
             "coords," + ",".join(c[2] for c in cols)]
    lines += [f"{k}," + ",".join(f"{v:.3f}" for v in row) for k, row in enumerate(values)]
    (tmp_path / "a.csv").write_text("\n".join(lines) + "\n")
    det = read_deeplabcut(tmp_path / "a.csv")
    assert det.joint_names == ("nose", "left_shoulder", "right_shoulder")
    np.testing.assert_allclose(det.xy[1, 0, 1], values[1, :2], atol=1e-3)
    assert np.isnan(det.xy[2, 0, 0]).all()
    cols = _dlc_columns(parts, ["a", "b"])
    lines = ["scorer," + ",".join(c[0] for c in cols), "individuals," + ",".join(c[1] for c in cols),
             "bodyparts," + ",".join(c[2] for c in cols), "coords," + ",".join(c[3] for c in cols),
             "img001.png," + ",".join(["1"] * 18), "img002.png," + ",".join(["2"] * 17)]
    (tmp_path / "m.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match="data row 2.*truncated"):
        read_deeplabcut(tmp_path / "m.csv")
    (tmp_path / "m.csv").write_text("\n".join(lines[:-1]) + "\n")
    det = read_deeplabcut(tmp_path / "m.csv")
    assert det.xy.shape == (1, 2, 3, 2) and det.frames.tolist() == [1]


def _write_fixed(path, cols, values, index):
    """A DataFrame the way pandas' format='fixed' stores it (MultiIndex columns)."""
    with h5py.File(path, "w") as h5:
        g = h5.create_group("df_with_missing")
        g.attrs["pandas_type"] = "frame"
        g.attrs["axis0_nlevels"] = len(cols[0])
        g.attrs["block0_items_nlevels"] = len(cols[0])
        for i in range(len(cols[0])):
            levels = sorted(set(c[i] for c in cols))
            for key in ("axis0", "block0_items"):
                g[f"{key}_level{i}"] = np.array([s.encode() for s in levels])
                g[f"{key}_label{i}"] = np.array([levels.index(c[i]) for c in cols])
        g["axis1"] = np.asarray(index)
        g["block0_values"] = values


def _write_table(path, cols, values):
    """DeepLabCut's default format='table': values in a compound table, columns in a pickled attribute."""
    import pickle

    with h5py.File(path, "w") as h5:
        g = h5.create_group("df_with_missing")
        dtype = np.dtype([("index", "<i8"), ("values_block_0", "<f8", (values.shape[1],))])
        rows = np.zeros(len(values), dtype)
        rows["index"], rows["values_block_0"] = np.arange(len(values)), values
        g["table"] = rows
        g["table"].attrs["non_index_axes"] = np.void(pickle.dumps([(1, cols)]))


@pytest.mark.parametrize("writer", ["fixed", "table"])
def test_deeplabcut_h5(tmp_path, rng, writer):
    cols = _dlc_columns(["left_knee", "right_knee"])
    values = rng.uniform(0, 500, (5, 6))
    values[:, 2::3] = 0.8
    path = tmp_path / "a.h5"
    _write_fixed(path, cols, values, np.arange(5)) if writer == "fixed" else _write_table(path, cols, values)
    det = read_deeplabcut(path)
    assert det.joint_names == ("left_knee", "right_knee") and det.frames.tolist() == list(range(5))
    np.testing.assert_allclose(det.xy[:, 0, 1], values[:, 3:5])
    np.testing.assert_allclose(det.score[:, 0, 0], 0.8)


def test_deeplabcut_h5_refuses_pickled_classes_and_bad_files(tmp_path):
    import pickle

    path = tmp_path / "evil.h5"
    with h5py.File(path, "w") as h5:
        g = h5.create_group("df")
        g["table"] = np.zeros(2, np.dtype([("index", "<i8"), ("values_block_0", "<f8", (3,))]))
        g["table"].attrs["non_index_axes"] = np.void(pickle.dumps([(1, [np.float64(1.0)])]))
    with pytest.raises(InputError, match="column names"):
        read_deeplabcut(path)
    (tmp_path / "trunc.h5").write_bytes(b"\x89HDF\r\n\x1a\n" + b"\0" * 10)
    with pytest.raises(InputError, match="HDF5"):
        read_deeplabcut(tmp_path / "trunc.h5")


def test_plain_csv_and_npz(tmp_path, rng):
    (tmp_path / "a.csv").write_text("frame,LKnee_x,LKnee_y,LKnee_score,nose_x,nose_y\n"
                                    "0,1,2,0.5,3,4\n1,,,0,5,6\n3,7,8,1,nan,9\n")
    det = read_plain_csv(tmp_path / "a.csv")
    assert det.joint_names == ("left_knee", "nose") and det.frames.tolist() == [0, 1, 3]
    assert np.isnan(det.xy[1, 0, 0]).all() and np.isnan(det.xy[2, 0, 1]).all() and det.score[0, 0, 1] == 1
    (tmp_path / "b.csv").write_text("frame,knee_x\n0,1\n")
    with pytest.raises(InputError, match="lack an _x or _y"):
        read_plain_csv(tmp_path / "b.csv")
    (tmp_path / "c.csv").write_text("frame,knee_x,knee_y\n0,1,x\n")
    with pytest.raises(InputError, match="row 1"):
        read_plain_csv(tmp_path / "c.csv")
    xy = rng.uniform(0, 100, (6, 2, 2))
    np.savez(tmp_path / "a.npz", xy=xy, joint_names=np.array(["LHip", "RHip"]), frames=np.arange(10, 16))
    det = read_plain_npz(tmp_path / "a.npz")
    assert det.joint_names == ("left_hip", "right_hip") and det.frames[0] == 10
    np.savez(tmp_path / "bad.npz", xy=np.zeros((6, 3, 2)), joint_names=np.array(["a", "b"]))
    with pytest.raises(InputError, match="'xy' must have shape"):
        read_plain_npz(tmp_path / "bad.npz")


def test_canonical_names_and_layout_lookup():
    assert canonical_name("LShoulder") == "left_shoulder" and canonical_name("R_Knee") == "right_knee"
    assert canonical_name("MidHip") == "pelvis" and canonical_name("tail base") == "tail_base"
    assert get_layout("body-25b") is BODY_25B
    with pytest.raises(ValueError, match="known layouts"):
        get_layout("BODY_135")

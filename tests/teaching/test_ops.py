"""Teaching-set operations: add from files with name mapping, info, remove, rename, export, merge, dedup, validate."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from base.errors import InputError
from base.joints import COCO17, canonical_name
from teaching import ops
from teaching.config import TeachConfig
from teaching.names import map_joints
from teaching.teaching_set import TeachingSet
from triangulate import Motion3D
from triangulate.formats import read_motion, write_motion

OPENPOSE_NAMES = ("Nose", "LEye", "REye", "LEar", "REar", "LShoulder", "RShoulder", "LElbow", "RElbow", "LWrist",
                  "RWrist", "LHip", "RHip", "LKnee", "RKnee", "LAnkle", "RAnkle")


def _moving(rng, frames=30, name="m", pause=(10, 20)):
    """A motion moving 2 cm/frame except during ``pause`` (frames identical)."""
    steps = np.full(frames, 0.02)
    steps[0] = 0
    steps[pause[0]:pause[1]] = 0
    base = rng.normal(0, 0.3, (17, 3))
    xyz = base + np.cumsum(steps)[:, None, None] * np.array([1.0, 0, 0])
    return Motion3D(xyz, COCO17, 60.0, name)


@pytest.mark.parametrize("raw, canonical", [
    ("LShoulder", "left_shoulder"), ("RKnee", "right_knee"), ("L_Shoulder", "left_shoulder"),
    ("LeftShoulder", "left_shoulder"), ("left.shoulder", "left_shoulder"), ("Nose", "nose"), ("REye", "right_eye"),
])
def test_canonical_names(raw, canonical):
    assert canonical_name(raw) == canonical


def test_map_joints_reorders_keeps_vocabulary_and_drops_the_rest(rng):
    names = ("Neck", "Chest") + OPENPOSE_NAMES[::-1]
    xyz = rng.normal(size=(4, 19, 3))
    mapped = map_joints(Motion3D(xyz, names, 30.0, "x"))
    assert mapped.joint_names == COCO17 + ("neck",)          # canonical order; Chest has no canonical name
    np.testing.assert_array_equal(mapped.joint("left_shoulder"), xyz[:, names.index("LShoulder")])
    target = map_joints(Motion3D(xyz[:, 2:-1], names[2:-1], 30.0, "x"), target=COCO17)
    assert target.joint_names == COCO17 and np.isnan(target.joint("nose")).all()
    with pytest.raises(InputError, match="several joints .* are 'nose'"):
        map_joints(Motion3D(xyz, names, 30.0, "x"), mapping={"Neck": "nose"})


def test_add_from_trc_with_openpose_names(tmp_path, rng):
    m = _moving(rng)
    src = write_motion(Motion3D(m.xyz, OPENPOSE_NAMES, 60.0, "take"), tmp_path / "take_01.trc")
    row = ops.add(tmp_path / "t.h5", src, name="swing", dedup=TeachConfig(dedup_threshold_mm=10.0),
                  metadata={"athlete": "A"}, up="y")   # a random body: no up axis to detect, OpenSim's y up given
    # the pause (frames 10-19 identical to frame 9) collapses onto frame 9
    assert {k: row[k] for k in ("motion", "kept", "original")} == {"motion": "swing", "kept": 20, "original": 30}
    assert row["joints"] == COCO17 and row["import"]["up_from"] == "given"
    with TeachingSet(tmp_path / "t.h5") as ts:
        s = ts.read_motion("swing")
    np.testing.assert_array_equal(s.frame_index, list(range(10)) + list(range(20, 30)))
    np.testing.assert_allclose(s.motion.xyz, m.xyz[s.frame_index], atol=1e-12)
    assert s.metadata == {"athlete": "A"} and s.provenance["source"] == "take_01.trc"
    assert len(s.provenance["source_sha256"]) == 64 and s.original_frames == 30


def test_info_remove_rename_export(tmp_path, rng):
    path = tmp_path / "t.h5"
    for name in ("a", "b", "c"):
        ops.add(path, _moving(rng, name=name))
    rows = ops.info(path)
    assert [r["motion"] for r in rows] == ["a", "b", "c"] and rows[0]["frames"] == 30
    assert rows[0]["duration_s"] == pytest.approx(0.5)
    size_before = path.stat().st_size
    ops.remove(path, ["b"])
    ops.rename(path, "c", "c2")
    with TeachingSet(path) as ts:
        assert ts.motion_names == ("a", "c2")
    assert path.stat().st_size < size_before  # repacked: HDF5 does not give space back by itself
    with pytest.raises(KeyError, match="no motion 'zz'"):
        ops.remove(path, ["a", "zz"])
    with TeachingSet(path) as ts:
        assert ts.motion_names == ("a", "c2")  # the failed remove changed nothing
    for suffix in (".trc", ".csv", ".c3d"):
        out = ops.export(path, "a", tmp_path / f"a{suffix}")
        with TeachingSet(path) as ts:  # C3D is float32 mm: ~1e-7 m
            np.testing.assert_allclose(read_motion(out).xyz, ts.read_motion("a").motion.xyz, atol=2e-7)


def test_merge_and_clash(tmp_path, rng):
    ops.add(tmp_path / "x.h5", _moving(rng, name="a"))
    ops.add(tmp_path / "y.h5", _moving(rng, name="b"))
    assert ops.merge([tmp_path / "x.h5", tmp_path / "y.h5"], tmp_path / "z.h5") == ["a", "b"]
    with TeachingSet(tmp_path / "z.h5") as ts:
        assert ts.motion_names == ("a", "b")
        assert ts.read_motion("b").provenance["merged_from"] == "y.h5"
    with pytest.raises(ValueError, match="already exists"):
        ops.merge([tmp_path / "x.h5"], tmp_path / "z.h5")
    with TeachingSet(tmp_path / "z.h5") as ts:
        assert ts.motion_names == ("a", "b")


def test_dedup_in_place_is_idempotent(tmp_path, rng):
    path = tmp_path / "t.h5"
    ops.add(path, _moving(rng, name="a"))
    assert ops.dedup(path, TeachConfig(dedup_threshold_mm=10.0)) == {"a": 20}
    with TeachingSet(path) as ts:
        first = ts.read_motion("a").frame_index
    assert ops.dedup(path, TeachConfig(dedup_threshold_mm=10.0)) == {"a": 20}
    with TeachingSet(path) as ts:
        np.testing.assert_array_equal(ts.read_motion("a").frame_index, first)
    # a larger threshold drops more, composing the frame map
    assert ops.dedup(path, TeachConfig(dedup_threshold_mm=30.0))["a"] < 20


def test_validate(tmp_path, rng):
    from mitori.synthetic import body_proportions
    from mitori.synthetic.broadcast import jumping_jack

    path = tmp_path / "t.h5"
    ops.add(path, jumping_jack(body_proportions(1.75), name="a"))
    assert ops.validate(path) == []
    with h5py.File(path, "r+") as h5:
        del h5["motions/a/xyz"]
    assert ops.validate(path) == ["motion 'a' is missing ['xyz']"]
    ops.create(tmp_path / "empty.h5")
    assert ops.validate(tmp_path / "empty.h5") == ["teaching set holds no motions"]
    with pytest.raises(FileExistsError):
        ops.create(tmp_path / "empty.h5")


def test_quality_follows_kept_frames(tmp_path, rng):
    m = _moving(rng)
    q = np.arange(30 * 17, dtype=float).reshape(30, 17)
    ops.add(tmp_path / "t.h5", m, dedup=TeachConfig(dedup_threshold_mm=10.0), quality={"reproj_error_px": q})
    with TeachingSet(tmp_path / "t.h5") as ts:
        s = ts.read_motion("m")
    np.testing.assert_array_equal(s.quality["reproj_error_px"], q[s.frame_index])


def test_add_keeps_the_triangulation_quality_of_the_kept_frames(tmp_path, rng):
    from triangulate.motion import save_motion_npz

    motion = _moving(rng, name="q")
    f = motion.n_frames
    err = np.arange(f, dtype=float)[:, None] * np.ones((1, 17))                  # frame number as the error
    save_motion_npz(motion, tmp_path / "q.npz", reproj_error_px=np.stack([err, err + 2]),
                    cameras_used=np.full((f, 17), 3))
    row = ops.add(tmp_path / "set.h5", tmp_path / "q.npz", dedup=TeachConfig(dedup_threshold_mm=5.0))
    with TeachingSet(tmp_path / "set.h5") as ts:
        stored = ts.read_motion("q")
    assert row["kept"] < f and sorted(stored.quality) == ["cameras_used", "reproj_error_px"]
    assert stored.quality["reproj_error_px"].shape == (row["kept"], 17)
    # Mean over the two cameras (e and e + 2) of the kept frames: the original frame number + 1.
    np.testing.assert_array_equal(stored.quality["reproj_error_px"][:, 0], stored.frame_index + 1.0)
    info = {r["motion"]: r for r in ops.info(tmp_path / "set.h5")}
    assert info["q"]["quality"]["cameras_used"] == 3.0


def test_add_rejects_malformed_quality_without_touching_the_set(tmp_path, rng):
    from base.errors import InputError
    from triangulate.motion import save_motion_npz

    ops.add(tmp_path / "set.h5", _moving(rng, name="first"))
    before = (tmp_path / "set.h5").read_bytes()
    motion = _moving(rng, name="bad")
    save_motion_npz(motion, tmp_path / "bad.npz", uncertainty_mm=np.ones((3, 17)))
    with pytest.raises(InputError, match="bad.npz.*uncertainty_mm"):
        ops.add(tmp_path / "set.h5", tmp_path / "bad.npz")
    assert (tmp_path / "set.h5").read_bytes() == before


def test_add_ignores_arrays_that_are_not_triangulation_quality(tmp_path, rng):
    from triangulate.motion import save_motion_npz

    motion = _moving(rng, name="extra")
    save_motion_npz(motion, tmp_path / "extra.npz", timestamps_s=np.arange(motion.n_frames) / 60.0)
    ops.add(tmp_path / "set.h5", tmp_path / "extra.npz")
    with TeachingSet(tmp_path / "set.h5") as ts:
        assert ts.read_motion("extra").quality == {}

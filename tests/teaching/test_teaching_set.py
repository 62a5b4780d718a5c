"""Teaching sets: round trip, atomic appends, and clear errors for damaged files."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from base.errors import InputError
from base.joints import COCO17
from teaching import TeachingSet
from triangulate import Motion3D


def _motion(rng, name="swing", frames=20):
    return Motion3D(rng.normal(0, 0.5, (frames, 17, 3)), COCO17, 59.94, name)


def test_round_trip(tmp_path, rng):
    path = tmp_path / "t.h5"
    a, b = _motion(rng, "a"), _motion(rng, "b", 7)
    with TeachingSet(path, "a") as ts:
        ts.add_motion(a, frame_index=np.arange(0, 40, 2), provenance={"source": "x.npz", "n": 3})
    with TeachingSet(path, "a") as ts:
        ts.add_motion(b)
    with TeachingSet(path) as ts:
        assert ts.motion_names == ("a", "b")
        stored = ts.read_motion("a")
        lib = ts.library()
    m, fi, prov = stored.motion, stored.frame_index, stored.provenance
    np.testing.assert_array_equal(m.xyz, a.xyz)
    assert m.joint_names == COCO17 and m.fps == 59.94 and m.name == "a"
    np.testing.assert_array_equal(fi, np.arange(0, 40, 2))
    assert prov == {"source": "x.npz", "n": 3}
    assert len(lib) == 27 and lib.motion_names == ("a", "b")
    np.testing.assert_array_equal(lib.motion_index, [0] * 20 + [1] * 7)
    np.testing.assert_array_equal(lib.frame_index[20:], np.arange(7))


def test_failed_append_leaves_old_file(tmp_path, rng):
    path = tmp_path / "t.h5"
    with TeachingSet(path, "a") as ts:
        ts.add_motion(_motion(rng, "a"))
    before = path.read_bytes()
    with pytest.raises(RuntimeError):
        with TeachingSet(path, "a") as ts:
            ts.add_motion(_motion(rng, "b"))
            raise RuntimeError("interrupted")
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == [".t.h5.lock", "t.h5"]  # no temporary left


def test_add_rejects_bad_motions(tmp_path, rng):
    with TeachingSet(tmp_path / "t.h5", "a") as ts:
        ts.add_motion(_motion(rng, "a"))
        with pytest.raises(ValueError, match="already exists"):
            ts.add_motion(_motion(rng, "a"))
        with pytest.raises(ValueError, match="no frames with finite joints"):
            ts.add_motion(Motion3D(np.full((5, 17, 3), np.nan), COCO17, 60, "nan"))
        with pytest.raises(ValueError, match="no frames"):
            ts.add_motion(Motion3D(np.zeros((0, 17, 3)), COCO17, 60, "empty"))
        ts.add_motion(Motion3D(np.zeros((3, 2, 3)), ("a", "b"), 60, "other"))  # schema 2: its own joints
        assert ts.joint_names == COCO17 + ("a", "b")
        with pytest.raises(ValueError, match="name"):
            ts.add_motion(_motion(rng, "a/b"))
    with TeachingSet(tmp_path / "t.h5") as ts, pytest.raises(ValueError, match="read-only"):
        ts.add_motion(_motion(rng, "c"))


def test_truncated_file(tmp_path, rng):
    path = tmp_path / "t.h5"
    with TeachingSet(path, "a") as ts:
        ts.add_motion(_motion(rng, "a", 2000))
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match="t.h5.*(truncated|damaged)"):
        with TeachingSet(path) as ts:
            ts.library()


def test_not_hdf5_and_wrong_schema(tmp_path):
    junk = tmp_path / "junk.h5"
    junk.write_text("hello")
    with pytest.raises(InputError, match="junk.h5: not a readable HDF5 file"):
        TeachingSet(junk)
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as h5:
        h5.create_dataset("x", data=[1])
    with pytest.raises(InputError, match="not a mitori teaching set"):
        TeachingSet(other)
    with h5py.File(other, "w") as h5:
        h5.attrs.update(schema="mitori.teaching", schema_version=99)
        h5.create_group("motions")
    with pytest.raises(InputError, match="schema version 99 is not supported"):
        TeachingSet(other)
    with pytest.raises(FileNotFoundError):
        TeachingSet(tmp_path / "missing.h5")


def test_missing_dataset_and_empty_set(tmp_path, rng):
    path = tmp_path / "t.h5"
    with TeachingSet(path, "w"):
        pass
    with TeachingSet(path) as ts, pytest.raises(InputError, match="holds no motions"):
        ts.library()
    with TeachingSet(path, "a") as ts:
        ts.add_motion(_motion(rng, "a"))
    with h5py.File(path, "r+") as h5:
        del h5["motions/a/frame_index"]
    with TeachingSet(path) as ts, pytest.raises(InputError, match=r"motion 'a' is missing \['frame_index'\]"):
        ts.read_motion("a")

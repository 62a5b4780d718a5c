"""Defects 7 and 10: hand-edited and crafted teaching sets. Links to other files, external storage and virtual
datasets (which would read any local file), soft links and loops, objects of the wrong kind, dtype or shape, and
damaged files are refused when a set is opened or a motion read: exit 1, one line naming the set, nothing
written, and no foreign byte in any output."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest
from fault_world import attack

SECRET = b"SECRET-" * 2000


def _secret_h5(work):
    with h5py.File(work / "secret.h5", "w") as h5:
        h5["data"] = np.frombuffer(SECRET[:30 * 17 * 3 * 8], dtype=np.float64).reshape(30, 17, 3)
        h5.create_group("motions").create_group("evil")
    return work / "secret.h5"


def _replace(group, name, **kwargs):
    del group[name]
    group.create_dataset(name, **kwargs)


def ext_link_motion(h5, work):
    h5["motions/evil"] = h5py.ExternalLink(str(_secret_h5(work)), "/motions/evil")


def ext_link_motions(h5, work):
    del h5["motions"]
    h5["motions"] = h5py.ExternalLink(str(_secret_h5(work)), "/motions")


def ext_link_xyz(h5, work):
    del h5["motions/swing/xyz"]
    h5["motions/swing/xyz"] = h5py.ExternalLink(str(_secret_h5(work)), "/data")


def dangling_ext_link(h5, work):
    h5["motions/evil"] = h5py.ExternalLink("missing.h5", "/x")


def soft_link(h5, work):
    h5["motions/alias"] = h5py.SoftLink("/motions/swing")


def soft_loop(h5, work):
    h5["motions/a"] = h5py.SoftLink("/motions/b")
    h5["motions/b"] = h5py.SoftLink("/motions/a")


def soft_link_xyz(h5, work):
    del h5["motions/swing/xyz"]
    h5["motions/swing/xyz"] = h5py.SoftLink("/motions/squat/xyz")


def external_storage(h5, work):
    (work / "secret.bin").write_bytes(SECRET)
    del h5["motions/swing/xyz"]
    h5["motions/swing"].create_dataset("xyz", shape=(30, 17, 3), dtype="f8",
                                       external=[(str(work / "secret.bin"), 0, 30 * 17 * 3 * 8)])


def virtual_dataset(h5, work):
    layout = h5py.VirtualLayout(shape=(30, 17, 3), dtype="f8")
    layout[:] = h5py.VirtualSource(str(_secret_h5(work)), "data", shape=(30, 17, 3))
    del h5["motions/swing/xyz"]
    h5["motions/swing"].create_virtual_dataset("xyz", layout)


def compound_xyz(h5, work):
    xyz = h5["motions/swing/xyz"][()]
    rec = np.zeros(xyz.shape[:2], dtype=[("x", "f8"), ("y", "f8"), ("z", "f8")])
    _replace(h5["motions/swing"], "xyz", data=rec)


def int_xyz(h5, work):
    _replace(h5["motions/swing"], "xyz", data=np.zeros((30, 17, 3), np.int32))


def flat_xyz(h5, work):
    _replace(h5["motions/swing"], "xyz", data=h5["motions/swing/xyz"][()].reshape(30, -1))


def xyz_as_group(h5, work):
    del h5["motions/swing/xyz"]
    h5["motions/swing"].create_group("xyz")


def float_frame_index(h5, work):
    _replace(h5["motions/swing"], "frame_index", data=np.arange(30) + 0.5)


def frame_index_2d(h5, work):
    _replace(h5["motions/swing"], "frame_index", data=np.arange(30).reshape(30, 1))


def numeric_joint_names(h5, work):
    _replace(h5["motions/swing"], "joint_names", data=np.arange(17))


def array_fps(h5, work):
    h5["motions/swing"].attrs["fps"] = np.array([60.0, 30.0])


def string_fps(h5, work):
    h5["motions/swing"].attrs["fps"] = "sixty"


def nan_fps(h5, work):
    h5["motions/swing"].attrs["fps"] = np.nan


def negative_fps(h5, work):
    h5["motions/swing"].attrs["fps"] = -60.0


def huge_fps(h5, work):
    h5["motions/swing"].attrs["fps"] = 1e300


def string_order(h5, work):
    h5["motions/swing"].attrs["order"] = "first"


def quality_as_dataset(h5, work):
    h5["motions/swing"].create_dataset("quality", data=np.zeros((30, 17)))


def motions_as_dataset(h5, work):
    del h5["motions"]
    h5.create_dataset("motions", data=np.zeros(3))


def motion_as_dataset(h5, work):
    del h5["motions/swing"]
    h5["motions"].create_dataset("swing", data=np.zeros((30, 17, 3)))


def schema_version_array(h5, work):
    h5.attrs["schema_version"] = np.array([2, 2])


def schema_version_text(h5, work):
    h5.attrs["schema_version"] = "2"


def schema_version_future(h5, work):
    h5.attrs["schema_version"] = 99


def no_schema(h5, work):
    del h5.attrs["schema"]


def missing_xyz(h5, work):
    del h5["motions/swing/xyz"]


# content a motion holds, found when it is read (not when the set is opened)
def quality_wrong_shape(h5, work):
    h5["motions/swing"].create_dataset("quality/reproj_error_px", data=np.zeros((3, 3)))


def provenance_list(h5, work):
    h5["motions/swing"].attrs["provenance"] = json.dumps([1, 2])


def provenance_duplicate_keys(h5, work):
    h5["motions/swing"].attrs["provenance"] = '{"source": "a.c3d", "source": "b.c3d"}'


def provenance_deep(h5, work):
    h5["motions/swing"].attrs["provenance"] = "[" * 500 + "]" * 500


def provenance_not_json(h5, work):
    h5["motions/swing"].attrs["provenance"] = "{not json"


def provenance_number(h5, work):
    h5["motions/swing"].attrs["provenance"] = np.float64(3.0)


def frame_index_short(h5, work):
    _replace(h5["motions/swing"], "frame_index", data=np.arange(10))


STRUCTURE = [ext_link_motion, ext_link_motions, ext_link_xyz, dangling_ext_link, soft_link, soft_loop, soft_link_xyz,
             external_storage, virtual_dataset, compound_xyz, int_xyz, flat_xyz, xyz_as_group, float_frame_index,
             frame_index_2d, numeric_joint_names, array_fps, string_fps, nan_fps, negative_fps, huge_fps, string_order,
             quality_as_dataset, motions_as_dataset, motion_as_dataset, schema_version_array, schema_version_text,
             schema_version_future, no_schema]
CONTENT = [quality_wrong_shape, provenance_list, provenance_duplicate_keys, provenance_deep, provenance_not_json,
           provenance_number, frame_index_short, missing_xyz]


def truncated(work):
    data = (work / "T.h5").read_bytes()
    (work / "BAD.h5").write_bytes(data[: len(data) // 2])


def empty(work):
    (work / "BAD.h5").write_bytes(b"")


def text(work):
    (work / "BAD.h5").write_text("motions: none\n")


def header_only(work):
    (work / "BAD.h5").write_bytes((work / "T.h5").read_bytes()[:512])


DAMAGED = [truncated, empty, text, header_only]

READERS = {
    "validate": ["teach", "validate", "BAD.h5"],
    "info": ["teach", "info", "BAD.h5"],
    "export": ["teach", "export", "BAD.h5", "swing", "-o", "out.trc"],
    "merge": ["teach", "merge", "BAD.h5", "-o", "new.h5"],
    "match": ["match", "BAD.h5", "A.json", "-o", "r.json"],
    "dedup": ["teach", "dedup", "BAD.h5", "--dedup-mm", "1"],
}
WRITERS = {
    "add": ["teach", "add", "BAD.h5", "m.npz", "--name", "extra"],
    "rename": ["teach", "rename", "BAD.h5", "squat", "crouch"],
    "remove": ["teach", "remove", "BAD.h5", "squat"],
    "migrate": ["teach", "migrate", "BAD.h5"],
}
OUTPUTS = ("out.trc", "new.h5", "r.json", ".new.h5.lock")


def _crafted(work, variant):
    with h5py.File(work / "T.h5", "r") as src, h5py.File(work / "BAD.h5", "w") as h5:
        for key, value in src.attrs.items():
            h5.attrs[key] = value
        src.copy(src["motions"], h5, name="motions")
        variant(h5, work)


@pytest.fixture
def here(work, monkeypatch):
    monkeypatch.chdir(work)
    return work


def _check(here, argv, command):
    proc = attack(here, argv, 1, "BAD.h5", outputs=OUTPUTS, stdout_report=command == "validate")
    for out in OUTPUTS:
        assert not (here / out).exists() or out.endswith(".lock")
    assert b"SECRET" not in proc.stdout.encode()
    return proc


OPENERS = ("validate", "info", "export", "merge", "match", "add", "rename")   # one of each way a set is opened


@pytest.mark.parametrize("command", OPENERS)
@pytest.mark.parametrize("variant", STRUCTURE, ids=lambda v: v.__name__)
def test_a_crafted_structure_is_refused_on_opening(here, variant, command):
    _crafted(here, variant)
    _check(here, {**READERS, **WRITERS}[command], command)


@pytest.mark.parametrize("command", sorted(READERS))
@pytest.mark.parametrize("variant", CONTENT, ids=lambda v: v.__name__)
def test_damaged_motion_content_is_refused_when_read(here, variant, command):
    _crafted(here, variant)
    _check(here, READERS[command], command)


@pytest.mark.parametrize("command", OPENERS)
@pytest.mark.parametrize("variant", DAMAGED, ids=lambda v: v.__name__)
def test_a_damaged_file_is_refused(here, variant, command):
    variant(here)
    _check(here, {**READERS, **WRITERS}[command], command)


def negative_frame_index(h5, work):
    _replace(h5["motions/swing"], "frame_index", data=np.arange(30) - 5)


@pytest.mark.parametrize("variant", [negative_frame_index, float_frame_index, quality_wrong_shape, frame_index_short],
                         ids=lambda v: v.__name__)
def test_validate_flags_bad_frame_numbers_and_quality(here, variant):
    """``teach validate`` on a set whose frame numbers or quality arrays were hand-edited: exit 1 naming the set
    and the motion (it passed before)."""
    _crafted(here, variant)
    proc = attack(here, ["teach", "validate", "BAD.h5"], 1, "BAD.h5", outputs=OUTPUTS, stdout_report=True)
    assert "swing" in proc.stdout + proc.stderr

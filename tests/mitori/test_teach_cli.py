"""``mitori teach``: every operation from the command line, and one-line errors for bad input."""

from __future__ import annotations

import pytest
from cli import mitori

from base.joints import COCO17
from triangulate import Motion3D
from triangulate.formats import write_motion

OPS = ("create", "add", "info", "remove", "rename", "export", "merge", "validate", "dedup")


def _cli(*args):
    """``mitori teach ARGS...``, in-process."""
    return mitori("teach", *args)


def _error(proc, code, needle):
    assert proc.returncode == code, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr and needle in lines[0], proc.stderr


@pytest.fixture
def motion_file(tmp_path):
    from mitori.synthetic import body_proportions
    from mitori.synthetic.broadcast import jumping_jack

    xyz = jumping_jack(body_proportions(1.75)).xyz[:40]                  # z up: the C3D lab convention
    names = tuple("L" + n[5:].title() if n.startswith("left_") else "R" + n[6:].title() if n.startswith("right_")
                  else n.title() for n in COCO17)  # OpenPose-style: LShoulder, RKnee, Nose
    return write_motion(Motion3D(xyz, names, 60.0, "take"), tmp_path / "take.c3d")


def test_help_lists_every_operation():
    out = _cli("--help").stdout
    assert all(op in out for op in OPS)


def test_operations(tmp_path, motion_file):
    t = tmp_path / "t.h5"
    assert _cli("create", t).returncode == 0
    proc = _cli("add", t, motion_file, "--name", "swing", "--dedup-mm", "1", "--meta", "athlete=A")
    assert proc.returncode == 0 and "added swing: kept 40 of 40 frames" in proc.stdout, proc.stderr
    assert _cli("add", t, motion_file, "--name", "swing2", "--up", "z").returncode == 0    # detected z: the same
    info = _cli("info", t).stdout
    assert "swing2" in info and "2 motions, 80 frames" in info
    assert _cli("rename", t, "swing2", "other").returncode == 0
    assert _cli("export", t, "other", "-o", tmp_path / "o.trc").returncode == 0 and (tmp_path / "o.trc").is_file()
    assert _cli("merge", t, "-o", tmp_path / "m.h5").returncode == 0
    assert "swing: " in _cli("dedup", t, "--dedup-mm", "5000").stdout
    assert _cli("remove", t, "other").returncode == 0
    proc = _cli("validate", t)
    assert proc.returncode == 0 and proc.stdout.strip().endswith("ok")
    assert "other" not in _cli("info", t).stdout


def test_errors(tmp_path, motion_file):
    t = tmp_path / "t.h5"
    _error(_cli("info", tmp_path / "none.h5"), 1, "teaching set not found")
    t.write_bytes(b"\x89HDF\r\n\x1a\n" + bytes(100))
    _error(_cli("info", t), 1, "not a readable HDF5 file")
    _error(_cli("add", t, motion_file), 1, "not a readable HDF5 file")
    good = tmp_path / "g.h5"
    assert _cli("add", good, motion_file).returncode == 0
    before = good.read_bytes()
    _error(_cli("add", good, motion_file), 1, "already exists")
    _error(_cli("remove", good, "nope"), 1, "no motion 'nope'")
    _error(_cli("add", good, motion_file, "--name", "x", "--map", "bad"), 2, "expected KEY=VALUE")
    _error(_cli("add", good, motion_file, "--name", "x", "--map", "Nose=nose", "--map", "Neck=nose"), 1,
           "'Nose' and 'Neck' are both mapped to 'nose'")
    _error(_cli("add", good, motion_file, "--name", "x", "--map", "Neck=neck"), 1,
           "names markers take.c3d does not have")
    _error(_cli("create", good), 1, "already exists")
    empty = tmp_path / "e.c3d"
    empty.write_bytes(b"")
    _error(_cli("add", good, empty, "--name", "y"), 1, "not a readable C3D file")
    assert good.read_bytes() == before  # no failed command changed the file

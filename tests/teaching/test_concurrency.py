"""Safety: a writer killed mid-append leaves the old file intact; readers are never disturbed; one writer at a time."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from base.errors import InputError
from base.joints import COCO17
from teaching import TeachingSet, ops
from triangulate import Motion3D

WRITER = textwrap.dedent("""
    import sys, time, numpy as np
    from teaching import TeachingSet
    from triangulate import Motion3D
    from base.joints import COCO17
    with TeachingSet(sys.argv[1], "a") as ts:
        ts.add_motion(Motion3D(np.zeros((5000, 17, 3)), COCO17, 60.0, "new"))
        print("written", flush=True)
        time.sleep(float(sys.argv[2]))
""")


def _base_set(path, rng):
    ops.add(path, Motion3D(rng.normal(size=(50, 17, 3)), COCO17, 60.0, "old"))
    return path.read_bytes()


def _start_writer(path, sleep_s):
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(path), str(sleep_s)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "written"  # the new motion is in the working copy, not committed
    return proc


def test_killed_writer_leaves_old_file_intact(tmp_path, rng):
    path = tmp_path / "t.h5"
    before = _base_set(path, rng)
    proc = _start_writer(path, 60)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert path.read_bytes() == before
    with TeachingSet(path) as ts:
        assert ts.motion_names == ("old",)
    assert any(p.suffix == ".tmp" for p in tmp_path.iterdir())  # the killed writer's working copy
    ops.add(path, Motion3D(np.ones((3, 17, 3)), COCO17, 60.0, "next"))  # the next writer clears it
    assert not any(p.suffix == ".tmp" for p in tmp_path.iterdir())
    with TeachingSet(path) as ts:
        assert ts.motion_names == ("old", "next")


def test_reader_during_append(tmp_path, rng):
    path = tmp_path / "t.h5"
    _base_set(path, rng)
    with TeachingSet(path) as reader:
        proc = _start_writer(path, 0)
        assert proc.wait(timeout=60) == 0
        # the reader still sees the file it opened, whole
        assert reader.motion_names == ("old",)
        assert reader.read_motion("old").motion.n_frames == 50
    with TeachingSet(path) as ts:
        assert ts.motion_names == ("old", "new")


def test_one_writer_at_a_time(tmp_path, rng, monkeypatch):
    from teaching import teaching_set

    monkeypatch.setattr(teaching_set, "LOCK_WAIT_S", 0.2)      # the second writer waits this long, then gives up
    path = tmp_path / "t.h5"
    _base_set(path, rng)
    proc = _start_writer(path, 30)
    try:
        with pytest.raises(InputError, match="another process has been writing"):
            ops.add(path, Motion3D(np.ones((3, 17, 3)), COCO17, 60.0, "clash"))
    finally:
        proc.kill()
        proc.wait()  # the lock dies with its process: no wait beyond this
    ops.add(path, Motion3D(np.ones((3, 17, 3)), COCO17, 60.0, "after"))
    with TeachingSet(path) as ts:
        assert ts.motion_names == ("old", "after")

"""The default triangulation's chunks on threads (triangulate.parallel): the same points bit for bit whatever
the number of threads, the chunks a function of the batch's shape alone, the thread count as configured, and
a forked child that still triangulates."""

from __future__ import annotations

import os

import numpy as np
import pytest
from rigs import make_rig

import triangulate.points as points
from triangulate import triangulate
from triangulate.config import TriangulateConfig
from triangulate.parallel import thread_count
from triangulate.robust import robust_points


@pytest.fixture(scope="module")
def scene():
    """4 cameras, 120 frames x 17 joints, 1 px noise, 8 % gross outliers, some observations missing."""
    rig = make_rig(4, seed=21)
    rng = np.random.default_rng(21)
    pts = rng.uniform([-1, -1, 0], [1, 1, 2], (120, 17, 3))
    xy = rig.project(pts) + rng.normal(0, 1.0, (4, 120, 17, 2))
    bad = rng.random((4, 120, 17)) < 0.08
    xy[bad] += rng.uniform(-80, 80, (bad.sum(), 2))
    xy[rng.random((4, 120, 17)) < 0.05] = np.nan
    return rig, pts, xy


@pytest.mark.parametrize("size", ["one chunk", "whole batch", "sampled gate"])
def test_same_points_for_any_number_of_threads(scene, monkeypatch, size):
    rig, pts, xy = scene                                         # 2040 points
    monkeypatch.setattr(points, "_CHUNK", 8192 if size == "one chunk" else 400)      # 1 or 6 chunks
    monkeypatch.setattr(points, "_WHOLE", 4096 if size == "whole batch" else 1000)
    monkeypatch.setattr(points, "_SAMPLE", 900)
    monkeypatch.setattr(points, "_SETTLE", 100)                  # settled in windows of a few chunks
    got = [triangulate(rig, xy, None, TriangulateConfig(threads=t)) for t in (1, 2, 3)]
    for other in got[1:]:
        np.testing.assert_array_equal(other, got[0])             # bit for bit
    assert np.nanmedian(np.linalg.norm(got[0] - pts, axis=-1)) < 4e-3   # outliers dropped: measured 2.9 mm
    if size == "whole batch":                                     # the gate measured on all points, as one chunk
        np.testing.assert_allclose(got[0], robust_points(rig, xy, None, TriangulateConfig()), atol=1e-12)


def test_chunks_depend_on_the_shape_alone():
    assert points._chunks(10, 1) == [slice(0, 10)]
    assert points._chunks(5000, 1) == [slice(0, 2500), slice(2500, 5000)]                  # two threads
    parts = points._chunks(100_000 // 17, 17)
    assert len(parts) == 13 and parts[-1].stop == 100_000 // 17                             # 8192 points at most
    assert max(p.stop - p.start for p in parts) * 17 <= points._CHUNK


def test_thread_count(monkeypatch):
    monkeypatch.setenv("MITORI_THREADS", "3")
    assert thread_count(0) == 3 and thread_count(1) == 1
    for value in ("", "zero", "0", "-2"):
        monkeypatch.setenv("MITORI_THREADS", value)
        assert thread_count(0) == len(os.sched_getaffinity(0))


def test_a_forked_child_triangulates_on_threads(scene):
    """The parent's thread pool has no threads in a forked child: the child gets a pool of its own."""
    rig, _, xy = scene
    conf = TriangulateConfig(threads=2)
    want = triangulate(rig, xy, None, conf)                      # the parent's pool now exists
    pid = os.fork()
    if pid == 0:                                                 # pragma: no cover - the child
        try:
            os._exit(0 if np.array_equal(triangulate(rig, xy, None, conf), want, equal_nan=True) else 3)
        except BaseException:
            os._exit(4)
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0

"""Defect 3 and 11: writers of one teaching set exclude each other however they spell its path (the lock is on
the resolved file), a second writer waits a bounded time for the first (and then either goes ahead or gives up
with one line), and a killed writer's temporary file is cleared by the next writer, which says so."""

from __future__ import annotations

import os
import threading
import time

import pytest
from fault_world import attack

from teaching.teaching_set import TeachingSet

SPELLINGS = {"symlink": "alias.h5", "dot": "./T.h5", "absolute": None, "updown": "sub/../T.h5", "plain": "T.h5"}


@pytest.fixture
def here(work, monkeypatch):
    monkeypatch.chdir(work)
    (work / "alias.h5").symlink_to("T.h5")
    (work / "sub").mkdir()
    return work


@pytest.fixture
def short_wait(monkeypatch):
    from teaching import teaching_set

    monkeypatch.setattr(teaching_set, "LOCK_WAIT_S", 0.05)


@pytest.mark.parametrize("second", sorted(SPELLINGS))
@pytest.mark.parametrize("first", ("alias.h5", "T.h5"))
def test_writers_exclude_each_other_through_any_spelling(here, short_wait, first, second):
    path = SPELLINGS[second] or str(here / "T.h5")
    with TeachingSet(here / first, "a") as holder:               # the first writer holds the set
        attack(here, ["teach", "add", path, "m.npz", "--name", "extra"], 1, "another process has been writing",
               outputs=(".T.h5.lock", holder._atomic.tmp.name))


@pytest.mark.parametrize("command", (["teach", "add", "alias.h5", "m.npz", "--name", "extra"],
                                     ["teach", "remove", "T.h5", "squat"]))
def test_a_second_writer_waits_for_the_first(here, monkeypatch, caplog, command):
    from teaching import teaching_set

    monkeypatch.setattr(teaching_set, "LOCK_WAIT_S", 20.0)
    first = TeachingSet(here / "T.h5", "a")
    timer = threading.Timer(0.3, first.close)                   # the first writer finishes while the second waits
    timer.start()
    try:
        attack(here, command, 0, changed=("T.h5", ".T.h5.lock", first._atomic.tmp.name))
    finally:
        timer.join()
    assert "waiting up to 20 s" in caplog.text


@pytest.mark.parametrize("command", (["teach", "add", "T.h5", "m.npz", "--name", "extra"],
                                     ["teach", "remove", "T.h5", "squat"], ["teach", "rename", "T.h5", "squat", "x"],
                                     ["teach", "dedup", "T.h5", "--dedup-mm", "1"]))
def test_a_killed_writers_temporary_file_is_cleared_with_a_warning(here, caplog, command):
    stale = here / ".T.h5.k1ll3d.tmp"
    stale.write_bytes(b"half a teaching set")
    old = time.time() - 3600
    os.utime(stale, (old, old))
    attack(here, command, 0, changed=("T.h5", ".T.h5.lock", stale.name))
    assert not stale.exists()
    assert "earlier writer was interrupted" in caplog.text and stale.name in caplog.text

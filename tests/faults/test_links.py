"""Defect 3: links, devices, folders and FIFOs as outputs. A symlink is written through (the real file changes,
the link stays); a dangling link, a link loop, a hard-linked file, a device, a FIFO or a folder is refused before
any work (exit 2) with the reason."""

from __future__ import annotations

import os
import shutil
import stat
from pathlib import Path

import pytest
from fault_world import attack

COMMANDS = {
    "match": (lambda o: ["match", "T.h5", "A.json", "-o", o], "out.json"),
    "export": (lambda o: ["teach", "export", "T.h5", "swing", "-o", o], "out.trc"),
    "merge": (lambda o: ["teach", "merge", "T.h5", "B.h5", "-o", o], "out.h5"),
    "create": (lambda o: ["teach", "create", o, "--overwrite"], "out.h5"),
    "add": (lambda o: ["teach", "add", o, "m.npz", "--name", "extra"], "out.h5"),
    "remove": (lambda o: ["teach", "remove", o, "swing"], "out.h5"),
    "rename": (lambda o: ["teach", "rename", o, "swing", "swung"], "out.h5"),
    "dedup": (lambda o: ["teach", "dedup", o, "--dedup-mm", "1"], "out.h5"),
    "migrate": (lambda o: ["teach", "migrate", o], "out.h5"),
    "triangulate": (lambda o: ["triangulate", "--calibration", "calib.toml", "--keypoints", "k.npz", "-o", o],
                    "out.npz"),
    "sync": (lambda o: ["sync", "--calibration", "calib.toml", "--keypoints", "k.npz", "-o", o], "out.json"),
}
KINDS = {"folder": "is a directory", "fifo": "a FIFO", "device": "a device", "dev_link": "a device",
         "dangling": "does not exist", "loop": "link loop", "hardlink": "hard links"}


def make(work: Path, name: str, kind: str) -> str:
    """An output path of ``kind`` in ``work``."""
    target = work / name
    if kind == "folder":
        target.mkdir()
    elif kind == "fifo":
        os.mkfifo(target)
    elif kind in ("device", "dev_link"):
        # a null device of the case's own (never /dev/null or /dev/full: code without the check, run as root,
        # renamed a file over /dev/null itself while this suite was written)
        node = work / "null_device"
        try:
            os.mknod(node, stat.S_IFCHR | 0o666, os.makedev(1, 3))
        except PermissionError:
            pytest.skip("making a device node needs root")
        if kind == "device":
            return str(node)
        target.symlink_to(node.name)
    elif kind == "dangling":
        target.symlink_to("nowhere/missing" + target.suffix)
    elif kind == "loop":
        target.symlink_to(f"loop2{target.suffix}")
        (work / f"loop2{target.suffix}").symlink_to(name)
    elif kind == "hardlink":
        shutil.copy(work / "T.h5", target)
        os.link(target, work / f"twin_{name}")
    return str(target)


@pytest.fixture
def here(work, monkeypatch):
    monkeypatch.chdir(work)
    return work


@pytest.mark.parametrize("kind", sorted(KINDS))
@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_unsafe_outputs_are_refused(here, command, kind):
    argv, name = COMMANDS[command]
    attack(here, argv(make(here, name, kind)), 2, KINDS[kind])


def _alias(here: Path, real: str, alias: str) -> Path:
    (here / alias).symlink_to(real)
    return here / alias


@pytest.mark.parametrize("argv, motions", [
    (["teach", "add", "alias.h5", "m.npz", "--name", "extra"], ("swing", "squat", "extra")),
    (["teach", "remove", "alias.h5", "squat"], ("swing",)),
    (["teach", "rename", "alias.h5", "squat", "crouch"], ("swing", "crouch")),
    (["teach", "dedup", "alias.h5", "--dedup-mm", "0.5"], ("swing", "squat")),
    (["teach", "create", "alias.h5", "--overwrite"], ()),
    (["teach", "merge", "B.h5", "-o", "alias.h5"], ("swing", "squat", "other")),
])
def test_a_symlinked_set_is_written_through_the_link(here, argv, motions):
    from teaching.teaching_set import TeachingSet

    link = _alias(here, "T.h5", "alias.h5")
    attack(here, argv, 0, changed=("T.h5", ".T.h5.lock"))
    assert link.is_symlink() and os.readlink(link) == "T.h5"        # the link stays a link
    with TeachingSet(here / "T.h5") as ts:                           # and the real file has the change
        assert ts.motion_names == motions


@pytest.mark.parametrize("suffix", (".trc", ".npz", ".csv"))
def test_an_export_through_a_symlink_replaces_the_real_file(here, suffix):
    from triangulate.formats import read_motion

    (here / f"real{suffix}").write_bytes(b"old")
    link = _alias(here, f"real{suffix}", f"alias{suffix}")
    attack(here, ["teach", "export", "T.h5", "squat", "-o", link.name], 0, changed=(f"real{suffix}",))
    assert link.is_symlink()
    assert read_motion(here / f"real{suffix}").n_frames == 30

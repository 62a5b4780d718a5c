"""Defects 5 and 11: Ctrl+C and SIGTERM mid-command unwind like an error (exit 130 / 143, one line, the old
file intact, the temporary file gone); an interrupt that library code swallowed still stops the commit; a
killed ``mitori run``'s workers die with it."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest
from fault_world import attack

COMMANDS = {
    "add": (["teach", "add", "T.h5", "m.npz", "--name", "extra"], "teaching.ops", "dedup_motion"),
    "merge": (["teach", "merge", "B.h5", "-o", "T.h5"], "teaching.teaching_set.TeachingSet", "add_motion"),
    "dedup": (["teach", "dedup", "T.h5", "--dedup-mm", "1"], "teaching.ops", "dedup_motion"),
    "remove": (["teach", "remove", "T.h5", "squat"], "teaching.teaching_set.TeachingSet", "remove_motion"),
    "rename": (["teach", "rename", "T.h5", "squat", "crouch"], "teaching.teaching_set.TeachingSet", "rename_motion"),
    "create": (["teach", "create", "T.h5", "--overwrite"], "teaching.teaching_set.TeachingSet", "_start_write"),
    "export_trc": (["teach", "export", "T.h5", "swing", "-o", "o.trc"], "triangulate.formats", "trc_text"),
    "export_h5": (["teach", "export", "T.h5", "swing", "-o", "o.h5"], "teaching.teaching_set.TeachingSet",
                  "read_motion"),
    "triangulate": (["triangulate", "--calibration", "calib.toml", "--keypoints", "k.npz", "-o", "o.npz"],
                    "triangulate.run", "triangulate_tracks"),
    "match": (["match", "T.h5", "A.json", "-o", "r.json"], "match.run", "match_clip"),
}
OUT = ("o.trc", "o.h5", "o.npz", "o.json", "r.json", ".T.h5.lock", ".o.h5.lock")


def _target(dotted: str):
    import importlib

    module, _, attr = dotted.rpartition(".")
    try:
        return getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError):
        return importlib.import_module(dotted)


@pytest.fixture
def here(work, monkeypatch):
    monkeypatch.chdir(work)
    return work


def _interrupting(original, sig):
    def wrapper(*args, **kwargs):
        os.kill(os.getpid(), sig)         # the handler raises at the next bytecode: inside this call
        time.sleep(0.01)
        return original(*args, **kwargs)
    return wrapper


@pytest.mark.parametrize("when", ("working", "committing"))
@pytest.mark.parametrize("sig", (signal.SIGINT, signal.SIGTERM), ids=("sigint", "sigterm"))
@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_an_interrupt_leaves_everything_as_it_was(here, monkeypatch, command, sig, when):
    argv, owner, name = COMMANDS[command]
    if when == "working":
        holder = _target(owner)
        if not hasattr(holder, name):
            pytest.skip(f"{owner} has no {name}")
        monkeypatch.setattr(holder, name, _interrupting(getattr(holder, name), sig))
    else:
        from base.files import AtomicFile

        monkeypatch.setattr(AtomicFile, "commit", _interrupting(AtomicFile.commit, sig))
    proc = attack(here, argv, 128 + sig, "interrupted", outputs=OUT)
    assert signal.getsignal(signal.SIGTERM) is not None          # the CLI put the previous handler back
    assert ("SIGTERM" in proc.stderr) == (sig == signal.SIGTERM)


@pytest.mark.parametrize("command", ("add", "merge", "remove", "rename", "dedup"))
def test_an_interrupt_swallowed_by_library_code_still_stops_the_commit(here, monkeypatch, command):
    """The handler ran, but its KeyboardInterrupt was lost in a destructor or a C callback ("Exception ignored"):
    the set must not be committed and the command must not exit 0."""
    from base import interrupts

    argv, owner, name = COMMANDS[command]
    holder = _target(owner)
    original = getattr(holder, name)

    def swallowed(*args, **kwargs):
        interrupts.note(signal.SIGINT)
        return original(*args, **kwargs)

    monkeypatch.setattr(holder, name, swallowed)
    attack(here, argv, 130, "interrupted", outputs=OUT)


WORKERS = textwrap.dedent("""
    import os, signal, sys, time
    from mitori.executors import open_executor

    def step(i):
        with open(os.path.join(sys.argv[1], f"worker_{os.getpid()}"), "w"):
            pass
        time.sleep(60)
        open(os.path.join(sys.argv[1], f"wrote_{i}"), "w").close()  # must never happen: the parent is gone

    def stop(signum, frame):               # what the CLI's handler does
        raise KeyboardInterrupt

    if __name__ == "__main__":
        signal.signal(signal.SIGTERM, stop)
        try:
            with open_executor("local", 2, 5.0) as submit:
                futures = [submit(step, i) for i in range(2)]
                print("started", flush=True)
                for f in futures:
                    f.result()
        except KeyboardInterrupt:
            sys.exit(143)
""")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as fh:           # a zombie has died; it only waits for its reaper
        return fh.read().split(")")[-1].split()[0] != "Z"


@pytest.mark.slow
@pytest.mark.parametrize("sig", (signal.SIGKILL, signal.SIGTERM), ids=("sigkill", "sigterm"))
def test_workers_die_with_their_parent(tmp_path, sig):
    script = tmp_path / "session.py"
    script.write_text(WORKERS)
    proc = subprocess.Popen([sys.executable, str(script), str(tmp_path)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "started"
    deadline = time.monotonic() + 20
    while len(list(tmp_path.glob("worker_*"))) < 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    workers = [int(p.name.split("_")[1]) for p in tmp_path.glob("worker_*")]
    assert len(workers) == 2
    os.kill(proc.pid, sig)
    proc.wait(timeout=20)
    deadline = time.monotonic() + 10
    while any(_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_alive(w) for w in workers), "workers outlived their parent"
    assert not list(tmp_path.glob("wrote_*"))
    if sig == signal.SIGTERM:
        assert proc.returncode == 143


@pytest.mark.parametrize(("sig", "nth"), ((signal.SIGTERM, 1), (signal.SIGINT, 2)), ids=("sigterm-1", "sigint-2"))
def test_an_interrupt_while_saving_figures_leaves_no_temporary_file(here, monkeypatch, sig, nth):
    """``match --figures`` stopped inside the ``nth`` PNG's savefig: exit 130 / 143, no ``.tmp`` in the figures
    folder, no results file; the pictures written before are complete PNGs (each renamed into place whole)."""
    from matplotlib.figure import Figure

    calls = []
    savefig = Figure.savefig

    def counting(self, *args, **kwargs):
        calls.append(1)
        return (_interrupting(savefig, sig) if len(calls) == nth else savefig)(self, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", counting)
    argv = ["match", "T.h5", "A.json", "-o", "r.json", "--figures", "figs"]
    if nth == 1:
        attack(here, argv, 128 + sig, "interrupted", outputs=OUT)
    else:
        from fault_world import mitori

        assert mitori(*argv).returncode == 128 + sig
    left = sorted(p.name for p in (here / "figs").iterdir()) if (here / "figs").exists() else []
    assert len(left) == nth - 1 and not (here / "r.json").exists(), left
    assert all((here / "figs" / n).read_bytes()[-8:-4] == b"IEND" for n in left)      # whole PNGs only

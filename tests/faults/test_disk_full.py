"""Defect 4: a full disk while writing. Simulated with a file-size limit (RLIMIT_FSIZE, set in this process for
the command's duration: writes beyond it fail with EFBIG, as they do with ENOSPC on a full disk; CPython ignores
SIGXFSZ) and by making HDF5's close fail as it does on ENOSPC. Each case runs in a forked child
(fault_world.forked: HDF5 is not safe to reuse in a process after a failed close). The old file survives byte
for byte, the temporary file is removed, and the failure is one line naming the file, exit 1."""

from __future__ import annotations

import contextlib
import resource
import subprocess
import sys

import pytest
from fault_world import attack, forked


@contextlib.contextmanager
def file_size_limit(limit: int):
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))


WRITES = {
    "add": (["teach", "add", "T.h5", "m.npz", "--name", "extra"], "T.h5"),
    "create": (["teach", "create", "new.h5"], "new.h5"),
    "merge_new": (["teach", "merge", "T.h5", "B.h5", "-o", "M.h5"], "M.h5"),
    "merge_into": (["teach", "merge", "B.h5", "-o", "T.h5"], "T.h5"),
    "remove": (["teach", "remove", "T.h5", "squat"], "T.h5"),
    "rename": (["teach", "rename", "T.h5", "squat", "crouch"], "T.h5"),
    "dedup": (["teach", "dedup", "T.h5", "--dedup-mm", "1"], "T.h5"),
    "export_trc": (["teach", "export", "T.h5", "swing", "-o", "out.trc"], "out.trc"),
    "export_csv": (["teach", "export", "T.h5", "swing", "-o", "out.csv"], "out.csv"),
    "export_npz": (["teach", "export", "T.h5", "swing", "-o", "out.npz"], "out.npz"),
    "export_h5": (["teach", "export", "T.h5", "swing", "-o", "out.h5"], "out.h5"),
    "export_c3d": (["teach", "export", "T.h5", "swing", "-o", "out.c3d"], "out.c3d"),
    "triangulate_npz": (["triangulate", "--calibration", "calib.toml", "--keypoints", "k.npz", "-o", "o.npz"],
                        "o.npz"),
    "triangulate_h5": (["triangulate", "--calibration", "calib.toml", "--keypoints", "k.npz", "-o", "o.h5"],
                       "o.h5"),
    "triangulate_c3d": (["triangulate", "--calibration", "calib.toml", "--keypoints", "k.npz", "-o", "o.c3d"],
                        "o.c3d"),
    "match": (["match", "T.h5", "A.json", "-o", "r.json"], "r.json"),
}


@pytest.fixture(scope="module", autouse=True)
def _loaded():
    """Import what the commands import once, here, so that no forked child pays for it."""
    import match.run  # noqa: F401
    import teaching.ops  # noqa: F401
    import triangulate.formats_h5  # noqa: F401
    import triangulate.run  # noqa: F401
    from mitori.config import load_config

    load_config()


@pytest.fixture
def here(work, monkeypatch):
    monkeypatch.chdir(work)
    return work


@pytest.mark.parametrize("limit", (400, 3000))
@pytest.mark.parametrize("case", sorted(WRITES))
def test_a_write_beyond_the_space_fails_cleanly(here, case, limit):
    if limit != 400 and case not in ("add", "create", "merge_into", "merge_new", "remove", "export_c3d",
                                     "triangulate_c3d"):
        pytest.skip("the second limit (failing mid-copy, not at creation) only for the set writers and C3D (ezc3d "
                    "ignores write errors: 3000 bytes keep the header and cut the 9728-byte file's point data)")
    argv, target = WRITES[case]

    def run():
        with file_size_limit(limit):
            attack(here, argv, 1, target, "file too large", outputs=(target, f".{target}.lock"))

    forked(run)


CLOSING = {k: WRITES[k] for k in ("add", "create", "merge_new", "merge_into", "remove", "rename", "dedup",
                                  "export_h5", "triangulate_h5")}


@pytest.mark.parametrize("error", ("runtime", "oserror"))
@pytest.mark.parametrize("case", sorted(CLOSING))
def test_closing_the_hdf5_file_fails_on_a_full_disk(here, monkeypatch, case, error):
    """HDF5 flushes its last blocks when the file closes: there the full disk shows (h5py raises RuntimeError
    carrying errno 28, or OSError). Nothing is committed and the temporary file goes."""
    import h5py

    close = h5py.File.close

    def failing_close(self):
        writable = bool(self.id) and self.mode == "r+"
        close(self)
        if writable:
            raise (RuntimeError("Can't decrement id ref count (file write failed: time = now, filename = 'x', "
                                "errno = 28, error message = 'No space left on device')") if error == "runtime"
                   else OSError(28, "No space left on device"))

    argv, target = CLOSING[case]

    def run():
        monkeypatch.setattr(h5py.File, "close", failing_close)
        attack(here, argv, 1, target, "no space left", outputs=(target, f".{target}.lock"))

    forked(run)


@pytest.mark.slow
def test_a_real_process_under_ulimit_f_exits_1_without_a_crash(work):
    """The same in a process of its own (``ulimit -f``): no traceback, no segfault at shutdown, no temp file."""
    before = (work / "T.h5").read_bytes()
    limit = lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (2000, resource.RLIM_INFINITY))  # noqa: E731
    proc = subprocess.run([sys.executable, "-m", "mitori", "teach", "add", "T.h5", "m.npz", "--name", "x"],
                          cwd=work, capture_output=True, text=True, preexec_fn=limit, timeout=120)
    assert proc.returncode == 1, proc.stderr
    assert proc.stderr.count("\n") == 1 and "T.h5" in proc.stderr and "file too large" in proc.stderr
    assert (work / "T.h5").read_bytes() == before
    assert not list(work.glob("*.tmp")) and not list(work.glob(".*.tmp"))


@pytest.mark.parametrize("keep", (0, 300, 4000))
def test_a_c3d_file_ezc3d_wrote_short_is_refused(here, monkeypatch, keep):
    """ezc3d reports no write error: a file it left short (here cut to ``keep`` bytes after it wrote, no size
    limit in force, so the reason is unknown: EIO) is caught by reading it back, not moved into place, exit 1."""
    import ezc3d

    write = ezc3d.c3d.write

    def short_write(self, path):
        write(self, path)
        with open(path, "r+b") as fh:
            fh.truncate(keep)

    monkeypatch.setattr(ezc3d.c3d, "write", short_write)
    attack(here, ["teach", "export", "T.h5", "swing", "-o", "out.c3d"], 1, "out.c3d", "came out short",
           outputs=("out.c3d", ".T.h5.lock"))

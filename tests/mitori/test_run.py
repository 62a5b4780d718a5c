"""``mitori run``: stamps skip unchanged steps, a change reruns downstream, --from, --force, --dry-run."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from mitori.cli import main
from mitori.config import load_config
from mitori.demo import write_inputs
from teaching.teaching_set import TeachingSet


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    """A lab session folder: the demo's input files and a config that names them relatively."""
    root = tmp_path_factory.mktemp("session")
    write_inputs(load_config(), root, boards=False)
    (root / "session.toml").write_text(
        '[run]\nout_dir = "out"\nfigures = false\n\n[inputs]\ncalibration = "truth/calibration.toml"\n'
        'annotations = ["inputs/broadcast_clicks.json"]\n\n'
        '[[inputs.trials]]\nname = "swing"\nkeypoints = "inputs/swing_tracks.npz"\n\n'
        '[[inputs.trials]]\nname = "squat"\nkeypoints = "inputs/squat_tracks.npz"\n')
    return root


def _run(capsys, *args):
    assert main(["run", *map(str, args)]) == 0
    return capsys.readouterr().out


def _ran(out: str) -> list[str]:
    return [line.split()[1] for line in out.splitlines() if line.startswith("run ")]


ALL = ["triangulate:swing", "triangulate:squat", "teach", "match:broadcast_clicks"]


def test_reruns(session, capsys, tmp_path):
    work = tmp_path / "s"
    shutil.copytree(session, work)
    cfg = work / "session.toml"
    assert _ran(_run(capsys, cfg)) == ALL
    first = (work / "out/match/broadcast_clicks.json").read_bytes()
    with TeachingSet(work / "out/teaching.h5") as ts:               # the triangulation's quality came along
        swing = ts.read_motion("swing")
    assert sorted(swing.quality) == ["cameras_used", "reproj_error_px", "uncertainty_mm"]
    assert swing.quality["cameras_used"].shape == swing.motion.xyz.shape[:2]
    assert 2 <= np.nanmedian(swing.quality["cameras_used"]) <= 6 and np.nanmedian(swing.quality["reproj_error_px"]) < 5
    assert _ran(_run(capsys, cfg)) == []                        # unchanged: nothing runs
    out = _run(capsys, cfg, "--set", "triangulate.min_cameras=3")
    assert _ran(out) == ALL                                     # triangulate changed: it and downstream rerun
    assert "[triangulate] config changed" in out
    out = _run(capsys, cfg, "--set", "triangulate.min_cameras=3", "--set", "match.parts=4")
    assert _ran(out) == ["match:broadcast_clicks"]              # only match changed
    assert _ran(_run(capsys, cfg)) == ALL                       # back to the file's config
    assert _ran(_run(capsys, cfg, "--from", "teach")) == ["teach", "match:broadcast_clicks"]
    assert _ran(_run(capsys, cfg, "--force")) == ALL
    assert (work / "out/match/broadcast_clicks.json").read_bytes() == first  # same config, same bytes


def test_dry_run_changes_nothing(session, capsys, tmp_path):
    work = tmp_path / "s"
    shutil.copytree(session, work)
    cfg = work / "session.toml"
    out = _run(capsys, cfg, "--dry-run")
    assert _ran(out) == ALL and "never ran here" in out and not (work / "out").exists()
    _run(capsys, cfg)
    (work / "inputs/squat_tracks.npz").write_bytes((work / "inputs/squat_tracks.npz").read_bytes() + b"")
    assert _ran(_run(capsys, cfg, "--dry-run")) == []
    shutil.copy(work / "inputs/swing_tracks.npz", work / "inputs/squat_tracks.npz")  # the squat input changed
    out = _run(capsys, cfg, "--dry-run")
    assert _ran(out) == ["triangulate:squat", "teach", "match:broadcast_clicks"]
    assert "changed" in out and "an upstream step reruns" in out


def test_resolved_config_reproduces_the_run(session, capsys, tmp_path):
    work = tmp_path / "s"
    shutil.copytree(session, work)
    _run(capsys, work / "session.toml")
    resolved = work / "out/config.resolved.toml"
    assert _ran(_run(capsys, resolved)) == []  # absolute paths: the same steps, already done
    doc = load_config(resolved)
    assert doc.inputs.trials[0].keypoints == str(work / "inputs/swing_tracks.npz")


def test_session_config_errors(tmp_path, capsys):
    cfg = tmp_path / "s.toml"
    cfg.write_text('[inputs]\ncalibration = "c.toml"\n')
    assert main(["run", str(cfg)]) == 2
    assert "trials is empty" in capsys.readouterr().err
    cfg.write_text('[[inputs.trials]]\nnam = "x"\n')
    assert main(["run", str(cfg)]) == 2
    assert "did you mean 'inputs.trials.0.name'" in capsys.readouterr().err


#: ``mitori run SESSION`` that stops itself (SIGSTOP) inside the teach step, after the first motion went into the
#: new teaching set's working copy: the lock is held and a temporary file is half-written.
_STOPS_MID_TEACH = """
import os, signal, sys
from teaching.teaching_set import TeachingSet
add_motion = TeachingSet.add_motion
def stopping_add_motion(self, *args, **kwargs):
    add_motion(self, *args, **kwargs)
    os.kill(os.getpid(), signal.SIGSTOP)
TeachingSet.add_motion = stopping_add_motion
from mitori.cli import main
sys.exit(main(["run", sys.argv[1]]))
"""


def test_killed_run_resumes_to_the_same_outputs(session, tmp_path):
    """A run killed mid-write (inside the teach step: triangulate done and stamped, the teaching set half-written)
    leaves the earlier outputs valid and no teaching set; the next run resumes and writes the same bytes."""
    import os
    import signal
    import subprocess
    import sys

    clean, killed = tmp_path / "clean", tmp_path / "killed"
    for work in (clean, killed):
        shutil.copytree(session, work)
    assert main(["run", str(clean / "session.toml")]) == 0
    proc = subprocess.Popen([sys.executable, "-c", _STOPS_MID_TEACH, str(killed / "session.toml")],
                            start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status = os.waitpid(proc.pid, os.WUNTRACED)                 # returns when the run has stopped itself
    assert os.WIFSTOPPED(status), "the run finished or died before the teach step"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    out = killed / "out"
    # the kill landed mid-run: triangulated and stamped, the teaching set only a temporary working copy
    assert (out / "motions/swing.npz").is_file() and (out / ".stamps/triangulate__swing.json").is_file()
    assert not (out / "teaching.h5").exists() and not (out / ".stamps/teach.json").exists()
    assert list(out.glob(".teaching.h5.*.tmp")) and not (out / "match").exists()
    assert main(["run", str(killed / "session.toml")]) == 0
    for name in ("motions/swing.npz", "motions/squat.npz", "teaching.h5", "match/broadcast_clicks.json"):
        a = (clean / "out" / name).read_bytes().replace(str(clean).encode(), b"")
        b = (out / name).read_bytes().replace(str(killed).encode(), b"")
        assert a == b, name
    assert not list(out.rglob("*.tmp"))  # no half-written file was left behind

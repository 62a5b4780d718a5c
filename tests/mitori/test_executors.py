"""Steps give bit-identical outputs in this process, in local worker processes and on a Dask cluster."""

from __future__ import annotations

import shutil

import pytest

from mitori.config import load_config
from mitori.demo import write_inputs
from mitori.pipeline import run_session

OUTPUTS = ("motions/swing.npz", "motions/squat.npz", "teaching.h5", "match/broadcast_clicks.json")
SESSION = ('[run]\nfigures = false\n'
           '[inputs]\ncalibration = "truth/calibration.toml"\nannotations = ["inputs/broadcast_clicks.json"]\n'
           '[[inputs.trials]]\nname = "swing"\nkeypoints = "inputs/swing_tracks.npz"\n'
           '[[inputs.trials]]\nname = "squat"\nkeypoints = "inputs/squat_tracks.npz"\n')


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    root = tmp_path_factory.mktemp("inputs")
    write_inputs(load_config(), root, boards=False)
    (root / "session.toml").write_text(SESSION)
    return root


def _run(inputs, tmp_path, name, *overrides):
    work = tmp_path / name
    shutil.copytree(inputs, work)
    config = load_config(work / "session.toml", [f"run.out_dir={str(work / 'out')!r}", *overrides])
    decisions = run_session(config, work)
    assert all(d.run for d in decisions)
    return {k: (work / "out" / k).read_bytes().replace(str(work).encode(), b"") for k in OUTPUTS}


@pytest.fixture(scope="module")
def in_process(inputs, tmp_path_factory):
    """The outputs of the session run in this process (what the other executors must reproduce)."""
    return _run(inputs, tmp_path_factory.mktemp("in_process"), "a", "run.workers=1")


def test_local_processes_match_in_process(inputs, in_process, tmp_path):
    assert _run(inputs, tmp_path, "b", "run.workers=2") == in_process


def test_dask_cluster_matches_in_process(inputs, in_process, tmp_path):
    distributed = pytest.importorskip("distributed")
    # one worker process: the steps still cross a process boundary (pickled, run elsewhere, results sent back);
    # a second worker only cost another interpreter start (~3 s of the suite)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=True, dashboard_address=None) as cluster:
        on_dask = _run(inputs, tmp_path, "d", f"run.scheduler={cluster.scheduler_address!r}")
    assert on_dask == in_process


def test_unreachable_scheduler_is_a_config_error(inputs, tmp_path):
    from base.errors import ConfigError

    with pytest.raises(ConfigError, match="cannot be reached"):
        _run(inputs, tmp_path, "x", "run.scheduler='tcp://127.0.0.1:9'", "run.scheduler_timeout_s=0.5")

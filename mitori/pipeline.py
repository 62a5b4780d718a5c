"""The pipeline of a session: steps built from a run config, run by :mod:`mitori.runner`.

Outputs, inside ``[run] out_dir``::

    boards/<camera>.npz             board detections per camera (with [inputs] boards)
    calibration.toml (+ _report/)   the calibrated rig (with [inputs] boards)
    motions/<trial>.npz (+ .json)   triangulated motions and their quality
    teaching.h5                     the teaching set
    match/<annotations>.json        match results, one file per annotation file
    figures/<annotations>/          score curves, fitted body axes and 3D poses (PNG), with [run] figures
    config.resolved.toml            the full config of the last run
    .stamps/<step>.json             what each step ran with
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Sequence
from pathlib import Path

from base.errors import ConfigError
from match import run as match_run
from mitori.config import RunConfig, save_resolved
from mitori.executors import open_executor
from mitori.runner import Decision, Step, execute, plan
from teaching import run as teach_run
from triangulate import run as triangulate_run

log = logging.getLogger(__name__)


def _path(base: Path, value: str) -> Path:
    path = Path(value)
    return path if path.is_absolute() else base / path


def build_steps(config: RunConfig, base: Path, out: Path) -> list[Step]:
    """The session's steps in order; paths in ``config.inputs`` are relative to ``base``.

    Raises:
        ConfigError: no calibration, no trials, or two trials with one name.
    """
    inputs = config.inputs
    if not inputs.calibration and not inputs.boards:
        raise ConfigError("[inputs] needs calibration (a calibration TOML) or boards (board footage per camera)")
    if not inputs.trials:
        raise ConfigError("[inputs] trials is empty: give at least one trial with name and keypoints")
    names = [t.name for t in inputs.trials]
    if len(set(names)) != len(names):
        raise ConfigError(f"[inputs] trials: names must be unique, got {names}")
    steps, motions = [], []
    if inputs.calibration:
        calibration = _path(base, inputs.calibration)
    else:
        from capture.calibration import (
            run as calibrate_run,  # OpenCV, only when there is board footage to calibrate from
        )

        calibrate_run.check_rig_board(config.calibrate)  # an ambiguous board: refused before any detection

        calibration, report = out / "calibration.toml", out / "calibration_report"
        detections = {}
        for cam, paths in inputs.boards.items():  # one step per camera: they run in parallel
            sources = calibrate_run.expand_sources([_path(base, s) for s in paths])
            detections[cam] = out / "boards" / f"{cam}.npz"
            steps.append(Step(f"detect:{cam}", "detect", config.calibrate, tuple(sources), (detections[cam],),
                              functools.partial(calibrate_run.main_detect, config.calibrate, sources,
                                                detections[cam]), {"camera": cam}))
        steps.append(Step("calibrate", "calibrate", config.calibrate, tuple(detections.values()),
                          (calibration, report / "report.json"),
                          functools.partial(calibrate_run.main_rig_detections, config.calibrate, detections,
                                            calibration, report), {"cameras": list(detections)}))
    for trial in inputs.trials:
        tracks, motion = _path(base, trial.keypoints), out / "motions" / f"{trial.name}.npz"
        steps.append(Step(f"triangulate:{trial.name}", "triangulate", config.triangulate, (calibration, tracks),
                          (motion, motion.with_suffix(".json")),
                          functools.partial(triangulate_run.main, config.triangulate, calibration, tracks, motion,
                                            trial.name), {"trial": trial.name}))
        motions.append(motion)
    teaching = out / "teaching.h5"
    steps.append(Step("teach", "teach", config.teach, tuple(motions), (teaching,),
                      functools.partial(teach_run.main, config.teach, motions, teaching, config.match.parts)))
    for value in inputs.annotations:
        notes = _path(base, value)
        result = out / "match" / f"{notes.stem}.json"
        figures = out / "figures" / notes.stem if config.run.figures else None
        steps.append(Step(f"match:{notes.stem}", "match", config.match, (teaching, notes), (result,),
                          functools.partial(match_run.main, config.match, teaching, notes, result, figures),
                          {"figures": config.run.figures}))
    return steps


def with_absolute_paths(config: RunConfig, base: Path) -> RunConfig:
    """``config`` with every path of ``[run]`` and ``[inputs]`` made absolute (relative ones are to ``base``)."""
    base = Path(base).resolve()
    inputs = config.inputs
    boards = {cam: [str(_path(base, s)) for s in sources] for cam, sources in inputs.boards.items()}
    trials = [t.model_copy(update={"keypoints": str(_path(base, t.keypoints))}) for t in inputs.trials]
    new_inputs = inputs.model_copy(update={
        "calibration": str(_path(base, inputs.calibration)) if inputs.calibration else "",
        "boards": boards, "trials": trials, "annotations": [str(_path(base, a)) for a in inputs.annotations]})
    run = config.run.model_copy(update={"out_dir": str(_path(base, config.run.out_dir))})
    return config.model_copy(update={"inputs": new_inputs, "run": run})


def run_session(config: RunConfig, base: Path, *, force: bool = False, from_stage: str | None = None,
                dry_run: bool = False) -> list[Decision]:
    """Run (or with ``dry_run`` only plan) the session; returns each step's decision in order.

    The resolved config, with absolute paths, is saved as ``out_dir/config.resolved.toml``: running it again
    from anywhere reproduces the run.
    """
    config = with_absolute_paths(config, base)
    out = Path(config.run.out_dir)
    steps = build_steps(config, base, out)
    stamps = out / ".stamps"
    if dry_run:
        return plan(steps, stamps, force, from_stage)
    save_resolved(config, out / "config.resolved.toml")
    with open_executor(config.run.scheduler, config.run.workers, config.run.scheduler_timeout_s) as submit:
        return execute(steps, stamps, force, from_stage, submit=submit)


def describe(decisions: Sequence[Decision]) -> str:
    """One line per step: ``run`` or ``skip``, its name, and why."""
    width = max((len(d.step.name) for d in decisions), default=0)
    return "\n".join(f"{'run ' if d.run else 'skip'}  {d.step.name:<{width}}  {d.reason}" for d in decisions)

"""The pipeline of a session: steps built from a run config, run by :mod:`mitori.runner`.

Outputs, inside ``[run] out_dir``::

    boards/<camera>.npz             board detections per camera (with [inputs] boards)
    calibration.toml (+ _report/)   the calibrated rig (with [inputs] boards)
    detect/<trial>/<camera>.npz     2D joints found in a trial camera's video or image folder (+ .png contact sheet)
    tracks/<trial>.npz              every camera's 2D tracks of a trial given per camera
    sync/<trial>.json               the cameras' time offsets (trials with sync = true)
    refine/calibration.toml         the rig refined from the subject, which triangulate then uses ([refine] enabled)
    refine/report.json              each camera's change (degrees, mm) and the error before and after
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
import os
from collections.abc import Sequence
from pathlib import Path

from base.config import StageConfig
from base.errors import ConfigError
from match import run as match_run
from mitori import session_tracks
from mitori.config import RunConfig, save_resolved
from mitori.executors import open_executor
from mitori.runner import Decision, Roots, Step, execute, plan
from mitori.session_config import Trial
from teaching import run as teach_run
from triangulate import run as triangulate_run

log = logging.getLogger(__name__)


_NO_SETTINGS = StageConfig()   # the tracks step has no table of its own: its parameters are the cameras' keys


def _path(base: Path, value: str) -> Path:
    path = Path(value).expanduser()
    return path if path.is_absolute() else base / path


def session_folder(config: RunConfig, config_dir: Path) -> Path:
    """The folder relative input paths are read from: ``[inputs] folder`` (relative to the config's folder), or
    the config file's folder."""
    return _path(Path(config_dir), config.inputs.folder) if config.inputs.folder else Path(config_dir)


def build_steps(config: RunConfig, base: Path, out: Path, source: str | os.PathLike | None = None) -> list[Step]:
    """The session's steps in order; paths in ``config.inputs`` are relative to ``base``.

    Args:
        source: the config file, named in errors.

    Raises:
        ConfigError: no calibration, no trials, two trials with one name, an input that does not exist or is
            of no known kind, ``[refine] trials`` naming no trial, or two steps that would write one file (names
            the key).
    """
    inputs = config.inputs
    if not Path(base).is_dir():
        raise ConfigError(f"inputs.folder: the session folder {base} is not a folder", source)
    if not inputs.calibration and not inputs.boards:
        raise ConfigError("[inputs] needs calibration (a calibration TOML or .qca) or boards (board footage per "
                          "camera)", source)
    if not inputs.trials:
        raise ConfigError("[inputs] trials is empty: give at least one trial with name and cameras (or keypoints)",
                          source)
    names = [t.name for t in inputs.trials]
    if len(set(names)) != len(names):
        raise ConfigError(f"[inputs] trials: names must be unique, got {names}", source)
    steps, motions, tracks = [], [], {}
    if inputs.calibration:
        calibration = _existing(base, inputs.calibration, "inputs.calibration", source)
    else:
        calibration = _calibrate_steps(config, base, out, steps)
    for k, trial in enumerate(inputs.trials):
        tracks[trial.name] = _tracks_steps(config, trial, f"inputs.trials.{k}", calibration, base, out, steps,
                                           source)
        if not config.refine.enabled:   # each trial's steps together, as --dry-run lists them
            motions.append(_triangulate_step(config, trial, calibration, *tracks[trial.name], out, steps))
    if config.refine.enabled:           # every trial's tracks, the rig refined from them, then triangulate
        calibration = _refine_step(config, calibration, tracks, out, steps, source)
        motions = [_triangulate_step(config, t, calibration, *tracks[t.name], out, steps) for t in inputs.trials]
    teaching = out / "teaching.h5"
    steps.append(Step("teach", "teach", config.teach, tuple(motions), (teaching,),
                      functools.partial(teach_run.main, config.teach, motions, teaching, config.match.parts)))
    for k, value in enumerate(inputs.annotations):
        notes = _existing(base, value, f"inputs.annotations.{k}", source)
        result = out / "match" / f"{notes.stem}.json"
        figures = out / "figures" / notes.stem if config.run.figures else None
        steps.append(Step(f"match:{notes.stem}", "match", config.match, (teaching, notes), (result,),
                          functools.partial(match_run.main, config.match, teaching, notes, result, figures),
                          {"figures": config.run.figures}, folders=(figures,) if figures else ()))
    _check_outputs(steps, source)
    return steps


def _existing(base: Path, value: str, key: str, source) -> Path:
    path = _path(base, value)
    if not path.exists():
        raise ConfigError(f"{key}: {path} not found", source)
    return path


def _calibrate_steps(config: RunConfig, base: Path, out: Path, steps: list[Step]) -> Path:
    """Board detection per camera (in parallel), then the rig; returns the calibration it writes."""
    from capture.calibration import run as calibrate_run  # OpenCV, only when there is board footage

    calibrate_run.check_rig_board(config.calibrate)  # an ambiguous board: refused before any detection
    calibration, report = out / "calibration.toml", out / "calibration_report"
    detections = {}
    for cam, paths in config.inputs.boards.items():
        sources = calibrate_run.expand_sources([_path(base, s) for s in paths])
        detections[cam] = out / "boards" / f"{cam}.npz"
        steps.append(Step(f"detect:{cam}", "detect", config.calibrate, tuple(sources), (detections[cam],),
                          functools.partial(calibrate_run.main_detect, config.calibrate, sources,
                                            detections[cam]), {"camera": cam}))
    steps.append(Step("calibrate", "calibrate", config.calibrate, tuple(detections.values()),
                      (calibration, report / "report.json"),
                      functools.partial(calibrate_run.main_rig_detections, config.calibrate, detections,
                                        calibration, report), {"cameras": list(detections)}))
    return calibration


def _tracks_steps(config: RunConfig, trial: Trial, key: str, calibration: Path, base: Path, out: Path,
                  steps: list[Step], source) -> tuple[Path, Path | None]:
    """A trial's steps up to its 2D tracks (detect per footage camera, tracks, sync); returns its tracks file and
    its offsets file (None without sync)."""
    offsets = None
    if trial.keypoints:
        tracks = _existing(base, trial.keypoints, f"{key}.keypoints", source)
    else:
        tracks = out / "tracks" / f"{trial.name}.npz"
        gathered = {}
        for cam, spec in trial.cameras.items():
            where = f"{key}.cameras.{cam}"
            path = _existing(base, spec.path, f"{where}.path", source)
            try:
                kind = session_tracks.source_kind(path, spec.format)
            except (ValueError, OSError) as exc:
                raise ConfigError(f"{where}.path: {exc}", source) from None
            fps = spec.fps if spec.fps is not None else trial.fps
            if kind in session_tracks.FOOTAGE:
                path = _detect_step(config, trial.name, cam, path, fps, out, steps)
                kind = "npz"
            gathered[cam] = {"path": str(path), "format": kind, "layout": spec.layout or trial.layout, "fps": fps}
        steps.append(Step(f"tracks:{trial.name}", "tracks", _NO_SETTINGS,
                          (calibration, *(Path(g["path"]) for g in gathered.values())), (tracks,),
                          functools.partial(session_tracks.gather_tracks, calibration, gathered, tracks,
                                            trial=trial.name, synced=trial.sync),
                          {"trial": trial.name, "synced": trial.sync,
                           "cameras": {c: {k: v for k, v in g.items() if k != "path"} for c, g in gathered.items()}}))
        if trial.sync:
            offsets = out / "sync" / f"{trial.name}.json"
            steps.append(Step(f"sync:{trial.name}", "sync", config.sync, (calibration, tracks), (offsets,),
                              functools.partial(session_tracks.sync_trial, config.sync, calibration, tracks,
                                                offsets), {"trial": trial.name}))
    return tracks, offsets


def _refine_step(config: RunConfig, calibration: Path, tracks: dict[str, tuple[Path, Path | None]], out: Path,
                 steps: list[Step], source) -> Path:
    """The rig refined from the trials' 2D joints (``[refine] trials``, default every trial); returns the refined
    calibration, which every trial is triangulated with."""
    from triangulate import selfcal_run

    names = list(dict.fromkeys(config.refine.trials or tracks))
    unknown = [n for n in names if n not in tracks]
    if unknown:
        raise ConfigError(f"refine.trials: no trial called {unknown[0]!r}; the trials are {list(tracks)}", source)
    chosen = [tracks[n] for n in names]
    refined, report = out / "refine" / "calibration.toml", out / "refine" / "report.json"
    inputs = (calibration, *(t for t, _ in chosen), *(o for _, o in chosen if o is not None))
    steps.append(Step("refine", "refine", config.refine, inputs, (refined, report),
                      functools.partial(selfcal_run.main, config.refine, calibration, chosen, refined, report),
                      {"trials": names}))
    return refined


def _triangulate_step(config: RunConfig, trial: Trial, calibration: Path, tracks: Path, offsets: Path | None,
                      out: Path, steps: list[Step]) -> Path:
    """A trial's triangulate step; returns its motion file."""
    motion = out / "motions" / f"{trial.name}.npz"
    steps.append(Step(f"triangulate:{trial.name}", "triangulate", config.triangulate,
                      (calibration, tracks) + ((offsets,) if offsets else ()), (motion, motion.with_suffix(".json")),
                      functools.partial(triangulate_run.main, config.triangulate, calibration, tracks, motion,
                                        trial.name, offsets=offsets), {"trial": trial.name}))
    return motion


def _detect_step(config: RunConfig, trial: str, cam: str, footage: Path, fps: float | None, out: Path,
                 steps: list[Step]) -> Path:
    """Joints from a camera's video or image folder (cameras run in parallel): returns the keypoint NPZ."""
    conf = config.detect if fps is None else config.detect.model_copy(update={"fps": fps})
    npz = out / "detect" / trial / f"{cam}.npz"
    outputs = (npz, npz.with_suffix(".png")) if conf.contact_sheet else (npz,)
    steps.append(Step(f"detect:{trial}/{cam}", "detect", conf, (footage,), outputs,
                      functools.partial(session_tracks.detect_camera, footage, npz, conf, f"detect {trial}/{cam}"),
                      {"trial": trial, "camera": cam}))
    return npz


def _check_outputs(steps: list[Step], source) -> None:
    """No two steps write one file (their results would overwrite each other, and share a stamp)."""
    writers: dict[Path, str] = {}
    for step in steps:
        for path in step.outputs:
            if path in writers:
                raise ConfigError(f"steps {writers[path]!r} and {step.name!r} would both write {path}; rename one "
                                  "of their inputs", source)
            writers[path] = step.name


def with_absolute_paths(config: RunConfig, base: Path) -> RunConfig:
    """``config`` with every path of ``[run]`` and ``[inputs]`` made absolute: the session folder
    (:func:`session_folder`) and the inputs in it, and ``out_dir`` (relative to ``base``, the config's folder)."""
    base = Path(base).resolve()
    inputs = config.inputs
    folder = session_folder(config, base)
    boards = {cam: [str(_path(folder, s)) for s in sources] for cam, sources in inputs.boards.items()}
    trials = [t.model_copy(update={
        "keypoints": str(_path(folder, t.keypoints)) if t.keypoints else "",
        "cameras": {c: dict(spec.model_dump(), path=str(_path(folder, spec.path))) for c, spec in t.cameras.items()}})
        for t in inputs.trials]
    new_inputs = inputs.model_copy(update={
        "folder": str(folder), "calibration": str(_path(folder, inputs.calibration)) if inputs.calibration else "",
        "boards": boards, "trials": [t.model_dump() for t in trials],
        "annotations": [str(_path(folder, a)) for a in inputs.annotations]})
    run = config.run.model_copy(update={"out_dir": str(_path(base, config.run.out_dir))})
    return config.model_copy(update={"inputs": new_inputs, "run": run})


def run_session(config: RunConfig, base: Path, *, force: bool = False, from_stage: str | None = None,
                dry_run: bool = False, source: str | os.PathLike | None = None) -> list[Decision]:
    """Run (or with ``dry_run`` only plan) the session; returns each step's decision in order.

    Args:
        base: the config file's folder: ``[run] out_dir`` is relative to it, and so are the inputs unless
            ``[inputs] folder`` says otherwise.
        source: the config file, named in errors.

    The resolved config, with absolute paths, is saved as ``out_dir/config.resolved.toml``: running it again
    from anywhere reproduces the run. Stamps name paths relative to the session folder and ``out_dir``.
    """
    config = with_absolute_paths(config, base)
    out = Path(config.run.out_dir)
    folder = Path(config.inputs.folder)
    steps = build_steps(config, folder, out, source)
    stamps, roots = out / ".stamps", Roots(folder, out)
    if dry_run:
        return plan(steps, stamps, force, from_stage, roots)
    save_resolved(config, out / "config.resolved.toml")
    with open_executor(config.run.scheduler, config.run.workers, config.run.scheduler_timeout_s) as submit:
        return execute(steps, stamps, force, from_stage, submit=submit, roots=roots)


def describe(decisions: Sequence[Decision]) -> str:
    """One line per step: ``run`` or ``skip``, its name, why, and how long it took."""
    width = max((len(d.step.name) for d in decisions), default=0)
    return "\n".join(f"{'run ' if d.run else 'skip'}  {d.step.name:<{width}}  {d.reason}"
                     + (f" ({d.seconds:.{1 if d.seconds >= 1 else 2}f} s)" if d.seconds is not None else "")
                     for d in decisions)

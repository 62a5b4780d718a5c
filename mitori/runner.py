"""Run steps that hand off through files, skipping a step only when its stamp says nothing changed.

A step's stamp records the hash of its stage's resolved config (and its own parameters), the content hash of
every input (a folder's: its files' names and contents), the content hash of every output it wrote (and of the
folders it writes into, e.g. the match figures), and the
mitori version. Paths in a stamp are relative to the session's folders (:class:`Roots`), so a session folder
copied or moved elsewhere reruns nothing. A step reruns when any of them changed, when an output is missing or
was modified, or when forced; a rerun changes its outputs and so the inputs of every step downstream, which
then rerun too. The stamp is written only after every output is in place (each written atomically), so a run
killed mid-step leaves no stamp and the next run redoes it.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import logging
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from base.errors import InputError
from base.files import file_sha256, package_version, read_document, write_text_atomic

if TYPE_CHECKING:
    from pydantic import BaseModel

log = logging.getLogger(__name__)

#: In order: 2D joints from footage and board corners, the rig, one tracks file per trial, camera time offsets,
#: the rig refined from the subject ([refine] enabled), 3D motions, the teaching set, match results.
STAGES = ("detect", "calibrate", "tracks", "sync", "refine", "triangulate", "teach", "match")


@dataclass(frozen=True)
class Step:
    """One unit of work: ``action()`` reads ``inputs`` and writes ``outputs``.

    Attributes:
        name: unique, e.g. ``"triangulate:swing_01"``.
        stage: one of :data:`STAGES`.
        config: the stage's resolved config table.
        inputs: files the step reads.
        outputs: files the step writes (each atomically).
        action: a picklable callable (a module-level function or ``functools.partial`` of one).
        params: anything else that changes the outputs (e.g. the trial's name), JSON-safe.
        folders: output folders the step writes files into whose names it picks (the match figures): the stamp
            records their content hash too, so a deleted or edited file in one reruns the step.
    """

    name: str
    stage: str
    config: BaseModel
    inputs: tuple[Path, ...]
    outputs: tuple[Path, ...]
    action: Callable[[], object]
    params: dict = field(default_factory=dict)
    folders: tuple[Path, ...] = ()

    def __post_init__(self):
        if self.stage not in STAGES:
            raise ValueError(f"step {self.name!r}: unknown stage {self.stage!r}")


@dataclass(frozen=True)
class Decision:
    """Whether a step runs, and why; ``seconds`` is how long it ran (wall clock, in its worker), once it has."""

    step: Step
    run: bool
    reason: str
    seconds: float | None = None


@dataclass(frozen=True)
class Roots:
    """The folders stamp paths are relative to: the session's input folder, then the outputs folder.

    A path under neither is recorded as it is (absolute), so moving such an input reruns the steps reading it.
    """

    session: Path | None = None
    out: Path | None = None

    def key(self, path: Path) -> str:
        """How ``path`` is named in a stamp: ``rel/path`` (session), ``<out>/rel/path`` (outputs), or absolute."""
        path = Path(os.path.abspath(path))
        for prefix, root in (("", self.session), ("<out>/", self.out)):
            if root is not None and path.is_relative_to(os.path.abspath(root)):
                return prefix + path.relative_to(os.path.abspath(root)).as_posix()
        return str(path)


def content_hash(path: Path) -> str:
    """SHA-256 of a file's bytes, or of a folder's files (names relative to it, and their hashes, in order)."""
    path = Path(path)
    if not path.is_dir():
        return file_sha256(path)
    digest = hashlib.sha256()
    for p in sorted(q for q in path.rglob("*") if q.is_file()):
        digest.update(f"{p.relative_to(path).as_posix()}\0{file_sha256(p)}\n".encode())
    return "dir:" + digest.hexdigest()


def config_hash(step: Step) -> str:
    """Hash of the step's stage, resolved config and parameters."""
    doc = {"stage": step.stage, "config": step.config.model_dump(mode="json"), "params": step.params}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def stamp_path(step: Step, stamps_dir: Path) -> Path:
    """``stamps_dir/<step name>.json``; ``:`` becomes ``__`` and ``/`` becomes ``+`` (names never hold ``+``)."""
    return stamps_dir / (step.name.replace(":", "__").replace("/", "+") + ".json")


def _hashes(paths: Sequence[Path], roots: Roots) -> dict[str, str]:
    return {roots.key(p): content_hash(p) for p in paths}


def _exists(path: Path) -> bool:
    return path.is_file() or path.is_dir()


def read_stamp(path: Path) -> dict | None:
    """The stamp at ``path`` as a dict, or None (with a warning naming the file) when it is not one.

    A stamp is mitori's own file but lives in the user's folder: hand-edited, cut short by a full disk or
    replaced, it is read like any input (:func:`base.files.read_document`), and one that is not a JSON object
    only means the step reruns, never an error.
    """
    try:
        stamp = read_document(path, "stamp", "json")
    except (InputError, OSError) as exc:
        log.warning("%s: ignoring this stamp (%s); the step reruns", path, getattr(exc, "detail", exc))
        return None
    if not isinstance(stamp, dict):
        log.warning("%s: ignoring this stamp (a JSON %s, not an object); the step reruns", path,
                    type(stamp).__name__)
        return None
    return stamp


def decide(step: Step, stamps_dir: Path, force: bool = False, upstream_reruns: bool = False,
           roots: Roots = Roots()) -> Decision:
    """Whether ``step`` must run: forced, never run, changed config/inputs/version, or outputs missing/changed."""
    path = stamp_path(step, stamps_dir)
    if force:
        return Decision(step, True, "forced")
    if not path.is_file():
        return Decision(step, True, "never ran here")
    stamp = read_stamp(path)
    if stamp is None:
        return Decision(step, True, "its stamp is unreadable")
    missing = [str(p) for p in step.outputs if not p.is_file()] + [str(p) for p in step.folders if not p.is_dir()]
    if missing:
        return Decision(step, True, f"output {missing[0]} is missing")
    if stamp.get("config") != config_hash(step):
        return Decision(step, True, f"[{step.stage}] config changed")
    if stamp.get("mitori_version") != package_version():
        return Decision(step, True, "mitori version changed")
    if upstream_reruns:
        return Decision(step, True, "an upstream step reruns")
    for label, paths in (("input", step.inputs), ("output", step.outputs + step.folders)):
        recorded = stamp.get(f"{label}s", {})
        if not isinstance(recorded, dict):
            return Decision(step, True, "its stamp is unreadable")
        for p in paths:
            if not _exists(p) or recorded.get(roots.key(p)) != content_hash(p):
                return Decision(step, True, f"{label} {p} changed")
    return Decision(step, False, "up to date")


def write_stamp(step: Step, stamps_dir: Path, roots: Roots = Roots(), seconds: float | None = None) -> None:
    """Record what ``step`` ran with and what it wrote (after its outputs are in place), and how long it took."""
    doc = {"step": step.name, "stage": step.stage, "config": config_hash(step), "mitori_version": package_version(),
           "inputs": _hashes(step.inputs, roots), "outputs": _hashes(step.outputs + step.folders, roots),
           "seconds": seconds}
    write_text_atomic(stamp_path(step, stamps_dir), json.dumps(doc, indent=1, sort_keys=True) + "\n")


def timed(action: Callable[[], object]) -> float:
    """Run ``action``; the wall-clock seconds it took (module level, so a worker process can run it)."""
    started = time.perf_counter()
    action()
    return time.perf_counter() - started


def _forced(step: Step, force: bool, from_stage: str | None) -> bool:
    if from_stage is not None and from_stage not in STAGES:
        raise ValueError(f"--from must be one of {', '.join(STAGES)}, got {from_stage!r}")
    return force or (from_stage is not None and STAGES.index(step.stage) >= STAGES.index(from_stage))


def plan(steps: Sequence[Step], stamps_dir: Path, force: bool = False, from_stage: str | None = None,
         roots: Roots = Roots()) -> list[Decision]:
    """What a run would do (for ``--dry-run``): a step reading a file an earlier running step writes runs too."""
    regenerated: set[Path] = set()
    decisions = []
    for step in steps:
        d = decide(step, stamps_dir, _forced(step, force, from_stage), bool(regenerated & set(step.inputs)), roots)
        if d.run:
            regenerated.update(step.outputs)
        decisions.append(d)
    return decisions


def execute(steps: Sequence[Step], stamps_dir: Path, force: bool = False, from_stage: str | None = None,
            submit=None, roots: Roots = Roots()) -> list[Decision]:
    """Run, stage by stage, the steps whose stamps do not match; a stage's steps may run in parallel.

    Each step is decided when its stage comes, after its upstream ran; a step reading a file that a step of
    this run wrote reruns even if the file came out bit-identical (as :func:`plan` predicts).

    Args:
        submit: ``submit(callable) -> future`` (a ``concurrent.futures`` or Dask executor's submit); None runs
            everything in this process.
        roots: the folders stamp paths are relative to.

    Returns:
        The decisions of every step, in order.
    """
    decisions, regenerated = [], set()
    for stage in STAGES:
        batch = [decide(s, stamps_dir, _forced(s, force, from_stage), bool(regenerated & set(s.inputs)), roots)
                 for s in steps if s.stage == stage]
        todo = [d.step for d in batch if d.run]
        regenerated.update(p for step in todo for p in step.outputs)
        if todo:
            log.info("%s: running %d step(s)", stage, len(todo))
        seconds = {}
        if submit is None or len(todo) < 2:
            for step in todo:
                seconds[step.name] = timed(step.action)
                write_stamp(step, stamps_dir, roots, seconds[step.name])
        else:
            futures = [(step, submit(functools.partial(timed, step.action))) for step in todo]
            errors = []
            for step, future in futures:  # stamp every step that finished, then report the first failure
                try:
                    seconds[step.name] = future.result()
                    write_stamp(step, stamps_dir, roots, seconds[step.name])
                except Exception as exc:  # noqa: BLE001 - re-raised below, after the others are stamped
                    errors.append(exc)
            if errors:
                raise errors[0]
        decisions.extend(dataclasses.replace(d, seconds=seconds.get(d.step.name)) for d in batch)
    return decisions

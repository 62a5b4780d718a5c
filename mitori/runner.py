"""Run steps that hand off through files, skipping a step only when its stamp says nothing changed.

A step's stamp records the hash of its stage's resolved config (and its own parameters), the content hash of
every input file, the content hash of every output it wrote, and the mitori version. A step reruns when any
of them changed, when an output is missing or was modified, or when forced; a rerun changes its outputs and
so the inputs of every step downstream, which then rerun too. The stamp is written only after every output
is in place (each written atomically), so a run killed mid-step leaves no stamp and the next run redoes it.
"""

from __future__ import annotations

import hashlib
import json
import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from pydantic import BaseModel

from base.files import file_sha256, package_version, write_text_atomic

log = logging.getLogger(__name__)

STAGES = ("detect", "calibrate", "triangulate", "teach", "match")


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
    """

    name: str
    stage: str
    config: BaseModel
    inputs: tuple[Path, ...]
    outputs: tuple[Path, ...]
    action: Callable[[], object]
    params: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.stage not in STAGES:
            raise ValueError(f"step {self.name!r}: unknown stage {self.stage!r}")


@dataclass(frozen=True)
class Decision:
    """Whether a step runs, and why."""

    step: Step
    run: bool
    reason: str


def config_hash(step: Step) -> str:
    """Hash of the step's stage, resolved config and parameters."""
    doc = {"stage": step.stage, "config": step.config.model_dump(mode="json"), "params": step.params}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def stamp_path(step: Step, stamps_dir: Path) -> Path:
    return stamps_dir / (step.name.replace(":", "__").replace("/", "_") + ".json")


def _hashes(paths: Sequence[Path]) -> dict[str, str]:
    return {str(p): file_sha256(p) for p in paths}


def decide(step: Step, stamps_dir: Path, force: bool = False, upstream_reruns: bool = False) -> Decision:
    """Whether ``step`` must run: forced, never run, changed config/inputs/version, or outputs missing/changed."""
    path = stamp_path(step, stamps_dir)
    if force:
        return Decision(step, True, "forced")
    if not path.is_file():
        return Decision(step, True, "never ran here")
    try:
        stamp = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError):
        return Decision(step, True, "its stamp is unreadable")
    missing = [str(p) for p in step.outputs if not p.is_file()]
    if missing:
        return Decision(step, True, f"output {missing[0]} is missing")
    if stamp.get("config") != config_hash(step):
        return Decision(step, True, f"[{step.stage}] config changed")
    if stamp.get("mitori_version") != package_version():
        return Decision(step, True, "mitori version changed")
    if upstream_reruns:
        return Decision(step, True, "an upstream step reruns")
    for label, paths in (("input", step.inputs), ("output", step.outputs)):
        recorded = stamp.get(f"{label}s", {})
        for p in paths:
            if not p.is_file() or recorded.get(str(p)) != file_sha256(p):
                return Decision(step, True, f"{label} {p} changed")
    return Decision(step, False, "up to date")


def write_stamp(step: Step, stamps_dir: Path) -> None:
    """Record what ``step`` ran with and what it wrote (after its outputs are in place)."""
    doc = {"step": step.name, "stage": step.stage, "config": config_hash(step), "mitori_version": package_version(),
           "inputs": _hashes(step.inputs), "outputs": _hashes(step.outputs)}
    write_text_atomic(stamp_path(step, stamps_dir), json.dumps(doc, indent=1, sort_keys=True) + "\n")


def _forced(step: Step, force: bool, from_stage: str | None) -> bool:
    if from_stage is not None and from_stage not in STAGES:
        raise ValueError(f"--from must be one of {', '.join(STAGES)}, got {from_stage!r}")
    return force or (from_stage is not None and STAGES.index(step.stage) >= STAGES.index(from_stage))


def plan(steps: Sequence[Step], stamps_dir: Path, force: bool = False, from_stage: str | None = None
         ) -> list[Decision]:
    """What a run would do (for ``--dry-run``): a step reading a file an earlier running step writes runs too."""
    regenerated: set[Path] = set()
    decisions = []
    for step in steps:
        d = decide(step, stamps_dir, _forced(step, force, from_stage), bool(regenerated & set(step.inputs)))
        if d.run:
            regenerated.update(step.outputs)
        decisions.append(d)
    return decisions


def execute(steps: Sequence[Step], stamps_dir: Path, force: bool = False, from_stage: str | None = None,
            submit=None) -> list[Decision]:
    """Run, stage by stage, the steps whose stamps do not match; a stage's steps may run in parallel.

    Each step is decided when its stage comes, after its upstream ran; a step reading a file that a step of
    this run wrote reruns even if the file came out bit-identical (as :func:`plan` predicts).

    Args:
        submit: ``submit(callable) -> future`` (a ``concurrent.futures`` or Dask executor's submit); None runs
            everything in this process.

    Returns:
        The decisions of every step, in order.
    """
    decisions, regenerated = [], set()
    for stage in STAGES:
        batch = [decide(s, stamps_dir, _forced(s, force, from_stage), bool(regenerated & set(s.inputs)))
                 for s in steps if s.stage == stage]
        todo = [d.step for d in batch if d.run]
        regenerated.update(p for step in todo for p in step.outputs)
        if todo:
            log.info("%s: running %d step(s)", stage, len(todo))
        if submit is None or len(todo) < 2:
            for step in todo:
                step.action()
                write_stamp(step, stamps_dir)
        else:
            futures = [(step, submit(step.action)) for step in todo]
            errors = []
            for step, future in futures:  # stamp every step that finished, then report the first failure
                try:
                    future.result()
                    write_stamp(step, stamps_dir)
                except Exception as exc:  # noqa: BLE001 - re-raised below, after the others are stamped
                    errors.append(exc)
            if errors:
                raise errors[0]
        decisions.extend(batch)
    return decisions

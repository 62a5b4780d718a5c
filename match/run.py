"""The match stage as a step of a run: teaching set + annotation file -> results JSON (and optional pictures).

Results file, format version 2::

    {"format": "mitori.match_results", "format_version": 2,
     "frames": [{"clip": "...", "query_frame": 0, "motion": "...", "teaching_frame": 123, "score": 1.2,
                 "camera": {...}, "joints3d": {"left_shoulder": [x, y, z], ...}, "runner_up": {...},
                 "scores": [...], "smoothed_scores": [...], "index_used": false, "rows_scored": 461, ...}, ...],
     "rows": {"motions": [...], "motion_index": [...], "frame_index": [...]},
     "config": {...}, "teaching_set": "...", "annotations": "..."}

``query_frame`` echoes the annotated (broadcast) frame and ``clip`` its clip; ``teaching_frame`` is the chosen
frame's original index in ``motion`` (``runner_up`` names its frame ``teaching_frame`` too); ``joints3d`` holds
every joint of the chosen teaching pose in the teaching set's coordinates, metres; ``scores`` and
``smoothed_scores`` are every library row's score before and after smoothing, and ``rows`` says which motion and
teaching frame row ``i`` of them is. Every field: ``docs/match_results.md``. Version 1 (no ``format`` key)
named the annotated frame ``frame``, the runner-up's frame ``frame`` and the curves ``e`` and ``e_w``
(``docs/match_results.md``).
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

from tqdm import tqdm

from base.errors import InputError
from base.files import write_text_atomic
from match.annotations import Annotations, load_annotations
from match.clip import match_clip
from match.config import MatchConfig, applied_smoothing, with_preset
from match.index import cache_dir, load_or_build
from match.result import MatchResult
from teaching.library import Library
from teaching.teaching_set import TeachingSet

log = logging.getLogger(__name__)

RESULTS_FORMAT = "mitori.match_results"
RESULTS_VERSION = 2


def prepare_index(library: Library, conf: MatchConfig, cache: Path | None = None):
    """The shortlist when ``conf.index`` asks for one on a library this size, else None: the cascade
    (:class:`match.shortlist.Shortlist`), or with ``kind = "similarity"`` the coarse index (cached in the
    directory ``cache``, see :func:`match.index.load_or_build`)."""
    if not conf.index.use(len(library)):
        return None
    if conf.index.kind == "cascade":
        from match.shortlist import Shortlist

        return Shortlist.build(library)
    return load_or_build(library, conf.index.views, cache)


def match_annotations(conf: MatchConfig, teaching: Path, annotations: Path | Annotations,
                      library: Library | None = None) -> list[MatchResult]:
    """Match every annotated frame against the teaching set ``teaching``, clip by clip.

    Args:
        conf: the ``[match]`` table.
        teaching: the teaching set (.h5), only read; with ``[match.index] kind = "similarity"`` its coarse index
            is cached in :func:`match.index.cache_dir` when ``conf.index.cache`` (the default cascade needs no
            cache).
        annotations: an annotation file, or already loaded annotations.
        library: the set's library when already read (skips reading ``teaching``).

    Returns:
        One :class:`MatchResult` per annotated frame, in file order.

    Raises:
        FileNotFoundError, InputError: unreadable files, or clicks that cannot be fitted (names the file).
    """
    if library is None:
        with TeachingSet(teaching) as ts:
            library = ts.library()
    notes = annotations if isinstance(annotations, Annotations) else load_annotations(annotations)
    index = prepare_index(library, conf, cache_dir() if conf.index.cache and conf.index.kind == "similarity" else None)
    if index is not None and conf.index.kind == "similarity":
        log.warning("%d teaching frames: the coarse index proposes %d per clicked frame and only those are fitted "
                    "(it can miss the exact search's choice; results record index_used and rows_scored; "
                    "--set match.index.mode=off fits every frame)", len(library), conf.index.candidates)
    elif index is not None:
        log.info("%d teaching frames: cheap fits of every row choose %d per clicked frame for the full fit "
                 "(results record index_used and rows_scored; --set match.index.mode=off fits every row)",
                 len(library), conf.index.candidates)
    clips: dict[str, list[int]] = {}
    for i, f in enumerate(notes.frames):
        clips.setdefault(f.clip, []).append(i)
    out: list[MatchResult | None] = [None] * len(notes.frames)
    jointly = [c for c, rows in clips.items() if applied_smoothing(conf, c, len(rows)).smoothing == "viterbi"
               and len(rows) >= 2]
    if jointly and notes.fps is None:
        log.warning("%s gives no fps: clip frames are taken to advance at the teaching motions' own frame rate "
                    "when matched jointly (clips %s); add \"fps\" to the file", _name(annotations),
                    ", ".join(repr(c) for c in jointly))
    for clip, rows in tqdm(clips.items(), desc="matching clips", unit="clip", disable=None, leave=False):
        try:
            results = match_clip(library, [notes.frames[i].clicks for i in rows], notes.fps, conf, index, clip)
        except InputError as exc:
            where = annotations if not isinstance(annotations, Annotations) else None
            raise InputError(exc.detail, where) from None
        for i, r in zip(rows, results):
            out[i] = r
    return out


def _name(annotations) -> str:
    return "the annotations" if isinstance(annotations, Annotations) else str(annotations)


def library_rows(library: Library) -> dict:
    """Which motion and original (teaching) frame each score-curve row is: ``{"motions": [name, ...],
    "motion_index": [m per row], "frame_index": [teaching frame per row]}``."""
    return {"motions": list(library.motion_names), "motion_index": library.motion_index.tolist(),
            "frame_index": library.frame_index.tolist()}


def results_document(conf: MatchConfig, results: list[MatchResult], teaching: Path, annotations: Path,
                     library: Library | None = None) -> dict:
    """The results file's JSON document (see the module docstring); ``rows`` maps the curves' rows to (motion,
    teaching frame) when ``library`` is given."""
    return {"format": RESULTS_FORMAT, "format_version": RESULTS_VERSION, "frames": [r.to_entry() for r in results],
            "rows": library_rows(library) if library is not None else None, "config": conf.model_dump(mode="json"),
            "teaching_set": str(teaching), "annotations": str(annotations)}


def main(conf: MatchConfig, teaching: Path, annotations: Path, output: Path, figures: Path | None = None) -> Path:
    """Match ``annotations`` against ``teaching``; write ``output`` (JSON) and, with ``figures``, PNG pictures.

    Nothing is written unless every frame was matched (failed fits are results, not errors).
    """
    with TeachingSet(teaching) as ts:
        library = ts.library()
    notes = load_annotations(annotations)
    results = match_annotations(conf, teaching, notes, library)
    if figures is not None:
        from match.figures import save_figures

        save_figures(results, library, notes, Path(figures), base=Path(annotations).parent)
    doc = results_document(conf, results, teaching, annotations, library)
    write_text_atomic(output, json.dumps(doc, indent=1, allow_nan=False) + "\n")
    log.info("wrote %s (%d frames)", output, len(results))
    return Path(output)


__all__ = ["match_annotations", "main", "prepare_index", "results_document", "with_preset"]

"""The match stage as a step of a run: teaching set + annotation file -> results JSON."""

from __future__ import annotations

import json
import logging
from pathlib import Path

from tqdm import tqdm

from capture.errors import InputError
from capture.fileio import write_text_atomic
from match.annotations import load_annotations
from match.config import MatchConfig
from match.matcher import match_clicks
from match.result import MatchResult
from teaching.dedup import parts_for
from teaching.teaching_set import TeachingSet

log = logging.getLogger(__name__)


def match_annotations(conf: MatchConfig, teaching: Path, annotations: Path) -> list[tuple[dict, MatchResult]]:
    """Match every annotated frame of ``annotations`` against the teaching set ``teaching``.

    Returns:
        One ``(frame info, MatchResult)`` per annotated frame, in file order.

    Raises:
        FileNotFoundError, InputError: unreadable files, or clicks that cannot be fitted (names the file).
    """
    with TeachingSet(teaching) as ts:
        library = ts.library()
    notes = load_annotations(annotations)
    out = []
    for f in tqdm(notes.frames, desc="matching frames", unit="frame", disable=None, leave=False):
        try:
            result = match_clicks(library, f.clicks, parts=parts_for(conf.parts), residual=conf.residual,
                                  smoothing=conf.smoothing, options=conf.fit_options())
        except InputError as exc:
            raise InputError(f"frame {f.clicks.frame}: {exc.detail}", annotations) from None
        out.append(({"query_frame": f.clicks.frame, "clip": f.clip, "image": f.image}, result))
    return out


def main(conf: MatchConfig, teaching: Path, annotations: Path, output: Path) -> Path:
    """Match ``annotations`` against ``teaching``; write ``output`` (JSON: one entry per annotated frame)."""
    results = match_annotations(conf, teaching, annotations)
    doc = {"teaching_set": str(teaching), "annotations": str(annotations), "config": conf.model_dump(mode="json"),
           "results": [{**result.to_dict(), **info} for info, result in results]}
    write_text_atomic(output, json.dumps(doc, indent=1, allow_nan=False) + "\n")
    log.info("wrote %s (%d frames)", output, len(results))
    return Path(output)

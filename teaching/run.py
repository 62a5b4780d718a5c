"""The teach stage as a step of a run: motion files -> a new teaching set, duplicates removed."""

from __future__ import annotations

import logging
from pathlib import Path

from teaching import ops
from teaching.config import TeachConfig
from teaching.teaching_set import TeachingSet

log = logging.getLogger(__name__)


def main(conf: TeachConfig, motions: list[Path], output: Path, match_parts=None) -> dict[str, int]:
    """Build the teaching set ``output`` from motion files, replacing any old one atomically.

    Each motion keeps the frames that survive duplicate removal (``conf.dedup_threshold_mm``); the map to
    original frame numbers and the provenance (source file name and hash, config, version) are stored with it.
    Every motion must have the joints the parts matching will use (``match_parts``, the run's ``[match] parts``;
    None: those duplicate removal compares) need.

    Returns:
        ``{motion name: kept frame count}``.

    Raises:
        FileNotFoundError, InputError: an unreadable motion file; ValueError: duplicate motion names, a motion
        lacking a needed joint (named).
    """
    kept: dict[str, int] = {}
    with TeachingSet(output, "w") as ts:
        for path in motions:
            row = ops.add_to(ts, path, dedup=conf, provenance={"config": conf.model_dump(mode="json")},
                             match_parts=match_parts)
            kept[row["motion"]] = row["kept"]
            log.info("motion %r: kept %d of %d frames", row["motion"], row["kept"], row["original"])
    return kept

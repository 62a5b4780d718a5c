"""The teach stage as a step of a run: motion files -> a new teaching set, duplicates removed."""

from __future__ import annotations

import logging
from pathlib import Path

from capture.fileio import file_sha256, package_version
from teaching.config import TeachConfig
from teaching.dedup import parts_for, remove_duplicates
from teaching.teaching_set import TeachingSet
from triangulate.motion import Motion3D, load_motion_npz

log = logging.getLogger(__name__)


def main(conf: TeachConfig, motions: list[Path], output: Path) -> dict[str, int]:
    """Build the teaching set ``output`` from motion files (``.npz``), replacing any old one atomically.

    Each motion keeps the frames that survive duplicate removal (``conf.dedup_threshold_mm``); the map to
    original frame numbers and the provenance (source file hash, config, version) are stored with it.

    Returns:
        ``{motion name: kept frame count}``.

    Raises:
        FileNotFoundError, InputError: an unreadable motion file; ValueError: duplicate motion names.
    """
    kept_counts: dict[str, int] = {}
    with TeachingSet(output, "w") as ts:
        for path in motions:
            motion = load_motion_npz(path)
            kept = remove_duplicates(motion.xyz, motion.joint_names, conf.dedup_threshold_mm / 1000.0,
                                     parts_for(conf.dedup_parts))
            provenance = {"source": Path(path).name, "source_sha256": file_sha256(path),
                          "config": conf.model_dump(mode="json"), "mitori_version": package_version(),
                          "original_frames": motion.n_frames}
            ts.add_motion(Motion3D(motion.xyz[kept], motion.joint_names, motion.fps, motion.name), kept, provenance)
            kept_counts[motion.name] = len(kept)
            log.info("motion %r: kept %d of %d frames", motion.name, len(kept), motion.n_frames)
    return kept_counts

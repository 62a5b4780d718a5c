"""Teaching-set operations on files, each one atomic: what ``mitori teach ...`` runs."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from base.errors import InputError
from base.files import file_sha256, package_version
from base.joints import COCO17, parts_for
from teaching.config import TeachConfig
from teaching.dedup import remove_duplicates
from teaching.names import joint_order
from teaching.teaching_set import StoredMotion, TeachingSet
from triangulate.formats import read_motion, read_motion_quality, write_motion
from triangulate.motion import Motion3D

Pathish = str | os.PathLike


def create(path: Pathish, overwrite: bool = False) -> Path:
    """Create an empty teaching set; FileExistsError if one is there and ``overwrite`` is False."""
    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path}: already exists (use `teach add` to add motions, or overwrite)")
    with TeachingSet(path, "w"):
        pass
    return path


def dedup_motion(motion: Motion3D, conf: TeachConfig | None,
                 frame_index: np.ndarray | None = None) -> tuple[Motion3D, np.ndarray]:
    """Duplicate removal on ``motion`` with ``conf.dedup_threshold_mm`` and ``conf.dedup_parts`` (None: keep every
    frame); returns the kept frames and their original frame numbers."""
    threshold_m = 0.0 if conf is None else conf.dedup_threshold_mm / 1000.0
    parts = parts_for(TeachConfig.default("dedup_parts") if conf is None else conf.dedup_parts)
    kept = remove_duplicates(motion.xyz, motion.joint_names, threshold_m, parts)
    original = np.arange(motion.n_frames) if frame_index is None else np.asarray(frame_index)
    return Motion3D(motion.xyz[kept], motion.joint_names, motion.fps, motion.name), original[kept]


def add(path: Pathish, source: Pathish | Motion3D, *, name: str | None = None, mapping: dict | None = None,
        dedup: TeachConfig | None = None, metadata: dict | None = None,
        quality: dict | None = None, provenance: dict | None = None, y_up: bool = True) -> dict:
    """Add a motion (a ``Motion3D`` or a TRC/C3D/CSV/HDF5/NPZ file) to the set at ``path`` (created if missing).

    Joint names are mapped onto the set's (or, for a new set, the canonical COCO-17 names) by
    :func:`teaching.names.map_joints`; duplicates are removed as the ``[teach]`` table ``dedup`` says (None, or a
    threshold of 0, keeps every frame).

    Returns:
        ``{"motion", "kept", "original"}``.

    Raises:
        FileNotFoundError, InputError: unreadable source or teaching set. ValueError: a name clash, joints the
        set needs but the motion lacks, an empty or all-NaN motion.
    """
    with TeachingSet(path, "a") as ts:
        return add_to(ts, source, name=name, mapping=mapping, dedup=dedup, metadata=metadata, quality=quality,
                      provenance=provenance, y_up=y_up)


def add_to(ts: TeachingSet, source: Pathish | Motion3D, *, name: str | None = None, mapping: dict | None = None,
           dedup: TeachConfig | None = None, metadata: dict | None = None,
           quality: dict | None = None, provenance: dict | None = None, y_up: bool = True) -> dict:
    """:func:`add` into a teaching set already open for writing."""
    prov = dict(provenance or {})
    if not isinstance(source, Motion3D):
        prov.update(source=Path(source).name, source_sha256=file_sha256(source))
        path, source = source, read_motion(source, y_up=y_up)
        if quality is None:                      # the triangulation's per-joint quality, when the file has it
            quality = read_motion_quality(path, source)
    motion = source if name is None else Motion3D(source.xyz, source.joint_names, source.fps, name)
    prov.setdefault("mitori_version", package_version())
    prov["dedup"] = ({"threshold_mm": 0.0, "parts": TeachConfig.default("dedup_parts")} if dedup is None else
                     {"threshold_mm": dedup.dedup_threshold_mm, "parts": dedup.dedup_parts})
    target = ts.joint_names or COCO17
    order = joint_order(motion.joint_names, target, mapping, f"motion {motion.name!r}")
    motion = Motion3D(motion.xyz[:, order], target, motion.fps, motion.name)
    kept_motion, frame_index = dedup_motion(motion, dedup)
    kept_quality = {k: np.asarray(v)[frame_index][:, order] for k, v in (quality or {}).items()}
    ts.add_motion(kept_motion, frame_index, prov, metadata, kept_quality, motion.n_frames)
    return {"motion": motion.name, "kept": kept_motion.n_frames, "original": motion.n_frames}


def info(path: Pathish) -> list[dict]:
    """One row per motion: name, frames kept and original, joints, fps, duration, NaN share, metadata."""
    rows = []
    with TeachingSet(path) as ts:
        for name in ts.motion_names:
            s = ts.read_motion(name)
            rows.append({
                "motion": name, "frames": s.motion.n_frames, "original_frames": s.original_frames,
                "joints": len(s.motion.joint_names), "fps": s.motion.fps,
                "duration_s": s.original_frames / s.motion.fps,
                "missing_pct": 100.0 * float(np.isnan(s.motion.xyz).any(-1).mean()),
                "quality": {k: float(np.nanmean(v)) for k, v in s.quality.items() if np.isfinite(v).any()},
                "metadata": s.metadata,
            })
    return rows


def remove(path: Pathish, names: list[str]) -> None:
    """Remove the named motions (KeyError naming the first absent one; nothing is removed then)."""
    with TeachingSet(path, "a") as ts:
        for name in names:
            ts.remove_motion(name)


def rename(path: Pathish, old: str, new: str) -> None:
    """Rename motion ``old`` to ``new``."""
    with TeachingSet(path, "a") as ts:
        ts.rename_motion(old, new)


def export(path: Pathish, name: str, output: Pathish, y_up: bool = True) -> Path:
    """Write motion ``name``'s kept frames to a TRC/CSV/C3D/HDF5/NPZ file (by suffix)."""
    with TeachingSet(path) as ts:
        stored = ts.read_motion(name)
    return write_motion(stored.motion, output, y_up=y_up)


def merge(inputs: list[Pathish], output: Pathish) -> list[str]:
    """Copy every motion of ``inputs`` (in order) into ``output`` (created if missing); names must not clash.

    Returns the names added. Raises ValueError on a name clash or different joint names (nothing written).
    """
    added = []
    with TeachingSet(output, "a") as out:
        for source in inputs:
            with TeachingSet(source) as ts:
                for name in ts.motion_names:
                    s = ts.read_motion(name)
                    out.add_motion(s.motion, s.frame_index, dict(s.provenance, merged_from=Path(source).name),
                                   s.metadata, s.quality, s.original_frames)
                    added.append(name)
    return added


def dedup(path: Pathish, conf: TeachConfig, names: list[str] | None = None) -> dict[str, int]:
    """Remove duplicate frames from stored motions (composing the frame map) with ``conf.dedup_threshold_mm``
    and ``conf.dedup_parts``; returns kept counts.

    The stored frames are the kept ones, so running it again with the same threshold changes nothing.
    """
    kept = {}
    with TeachingSet(path, "a") as ts:
        for name in names or ts.motion_names:
            s = ts.read_motion(name)
            motion, frame_index = dedup_motion(s.motion, conf, s.frame_index)
            local = np.searchsorted(s.frame_index, frame_index)
            quality = {k: v[local] for k, v in s.quality.items()}
            prov = dict(s.provenance, dedup={"threshold_mm": conf.dedup_threshold_mm, "parts": conf.dedup_parts})
            ts.replace_motion(StoredMotion(motion, frame_index, s.original_frames, prov, s.metadata, quality))
            kept[name] = motion.n_frames
    return kept


def validate(path: Pathish) -> list[str]:
    """Check every motion of a teaching set; returns the problems found (empty when the file is sound).

    Raises:
        FileNotFoundError, InputError: the file cannot be opened as a teaching set at all.
    """
    problems = []
    with TeachingSet(path) as ts:
        joints = None
        for name in ts.motion_names:
            try:
                s = ts.read_motion(name)
            except InputError as exc:
                problems.append(exc.detail)
                continue
            joints = joints or s.motion.joint_names
            if s.motion.joint_names != joints:
                problems.append(f"motion {name!r}: joint names differ from the first motion's")
            if not np.isfinite(s.motion.xyz).any():
                problems.append(f"motion {name!r}: no finite joints")
            if np.any(np.diff(s.frame_index) <= 0) or (len(s.frame_index) and s.frame_index[-1] >= s.original_frames):
                problems.append(f"motion {name!r}: frame_index is not increasing within 0..{s.original_frames - 1}")
        if not ts.motion_names:
            problems.append("teaching set holds no motions")
    return problems

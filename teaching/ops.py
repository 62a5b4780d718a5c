"""Teaching-set operations on files, each one atomic: what ``mitori teach ...`` runs."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from base.files import file_sha256, package_version
from base.joints import parts_for
from teaching.config import TeachConfig
from teaching.dedup import remove_duplicates, warn_jitter
from teaching.names import check_needed, needed_joints
from teaching.teaching_set import StoredMotion, TeachingSet
from triangulate.formats import read_motion, read_motion_quality, write_motion
from triangulate.formats_import import import_motion
from triangulate.formats_mapping import JointMap, apply_joint_map, is_named, vocabulary_order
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


def add(path: Pathish, source: Pathish | Motion3D, *, name: str | None = None,
        mapping: dict | JointMap | None = None, dedup: TeachConfig | None = None, metadata: dict | None = None,
        quality: dict | None = None, provenance: dict | None = None, up: str | None = None,
        units: str | float | None = None, match_parts=None) -> dict:
    """Add a motion (a ``Motion3D`` or a BVH/TRC/C3D/CSV/HDF5/NPZ file) to the set at ``path`` (created if missing).

    Files are read by :func:`triangulate.formats_import.import_motion` (joints named through the skeleton's naming
    or ``mapping``, metres, z up; units and up axis from the file, given, or detected). The motion keeps its own
    joints (canonical ones plus the extras ``mapping`` names); it must have every joint that the parts matched
    (``match_parts``) and compared by duplicate removal (``dedup.dedup_parts``) need. Duplicates are removed as the
    ``[teach]`` table ``dedup`` says (None, or a threshold of 0, keeps every frame).

    Args:
        mapping: ``{source: joint}`` renames (``--map``) or a :class:`~triangulate.formats_mapping.JointMap`.
        up, units: the file's up axis and units where it states none (None: detected).
        match_parts: the parts matching will use (``4``, ``8``, ``"all"``; None: only duplicate removal's).

    Returns:
        ``{"motion", "kept", "original", "joints", "import"}`` (``import``: where units and axes came from).

    Raises:
        FileNotFoundError, InputError: unreadable source or teaching set, units or up axis that cannot be told.
        ValueError: a name clash, joints the parts need but the motion lacks (named exactly), an empty or all-NaN
            motion.
    """
    with TeachingSet(path, "a") as ts:
        return add_to(ts, source, name=name, mapping=mapping, dedup=dedup, metadata=metadata, quality=quality,
                      provenance=provenance, up=up, units=units, match_parts=match_parts)


def _needs(dedup: TeachConfig | None, match_parts) -> tuple[tuple[str, ...], str]:
    """The joints a motion must have, and what needs them (for the message)."""
    dedup_parts = TeachConfig.default("dedup_parts") if dedup is None else dedup.dedup_parts
    parts = (dedup_parts,) if match_parts is None else (dedup_parts, match_parts)
    why = (f"duplicate removal over {dedup_parts} parts" if match_parts is None else
           f"matching with {match_parts} parts" + ("" if set(needed_joints(dedup_parts)) <= set(needed_joints(
               match_parts)) else f" and duplicate removal over {dedup_parts} parts"))
    return needed_joints(*parts), why


def _read_source(source: Pathish | Motion3D, joint_map: JointMap, up, units, quality) -> tuple:
    """``(named motion, report, raw quality, raw joint names, provenance)`` of a file or a ``Motion3D``."""
    if isinstance(source, Motion3D):
        if not joint_map.joints and is_named(source.joint_names):    # named already (an import, a synthetic body)
            order = vocabulary_order(list(source.joint_names))
            motion = Motion3D(source.xyz[:, [source.joint_names.index(j) for j in order]], tuple(order), source.fps,
                              source.name)
            return motion, {"joints_from": {j: [j] for j in order}, "dropped": []}, quality, source.joint_names, {}
        motion, report = apply_joint_map(source, joint_map)
        return motion, report, quality, source.joint_names, {}
    prov = {"source": Path(source).name, "source_sha256": file_sha256(source)}
    motion, report = import_motion(source, joint_map=joint_map, up=up, units=units)
    raw_names = motion.joint_names
    if quality is None and Path(source).suffix.lower() in (".npz", ".h5", ".hdf5"):
        raw = read_motion(source, y_up=False)        # the triangulation's per-joint quality, when the file has it
        quality, raw_names = read_motion_quality(source, raw), raw.joint_names
    return motion, report, quality, raw_names, prov


def _quality_of(quality: dict | None, raw_names, joints_from: dict) -> dict[str, np.ndarray]:
    """Quality arrays ``(F, J)`` of the source joints onto the named joints: a joint made of one source keeps its
    numbers; a mean of several markers has none (NaN)."""
    out = {}
    for key, value in (quality or {}).items():
        value = np.asarray(value, float)
        cols = [raw_names.index(s[0]) if len(s) == 1 and s[0] in raw_names else -1 for s in joints_from.values()]
        padded = np.concatenate([value, np.full(value.shape[:1] + (1,), np.nan)], axis=1)
        out[key] = padded[:, cols]
    return out


def add_to(ts: TeachingSet, source: Pathish | Motion3D, *, name: str | None = None,
           mapping: dict | JointMap | None = None, dedup: TeachConfig | None = None, metadata: dict | None = None,
           quality: dict | None = None, provenance: dict | None = None, up: str | None = None,
           units: str | float | None = None, match_parts=None) -> dict:
    """:func:`add` into a teaching set already open for writing."""
    joint_map = mapping if isinstance(mapping, JointMap) else JointMap.from_pairs(mapping or {})
    motion, report, quality, raw_names, prov = _read_source(source, joint_map, up, units, quality)
    if name is not None:
        motion = Motion3D(motion.xyz, motion.joint_names, motion.fps, name)
    needs, why = _needs(dedup, match_parts)
    check_needed(motion, needs, why, report["dropped"])
    prov = dict(provenance or {}) | prov
    prov.setdefault("mitori_version", package_version())
    prov["dedup"] = ({"threshold_mm": 0.0, "parts": TeachConfig.default("dedup_parts")} if dedup is None else
                     {"threshold_mm": dedup.dedup_threshold_mm, "parts": dedup.dedup_parts})
    prov["import"] = report
    kept_motion, frame_index = dedup_motion(motion, dedup)
    kept_quality = {k: v[frame_index] for k, v in _quality_of(quality, raw_names, report["joints_from"]).items()}
    ts.add_motion(kept_motion, frame_index, prov, metadata, kept_quality, motion.n_frames)
    warn_jitter(kept_motion.name, motion, dedup)
    return {"motion": motion.name, "kept": kept_motion.n_frames, "original": motion.n_frames,
            "joints": motion.joint_names, "import": {k: v for k, v in report.items() if k not in
                                                     ("joints_from", "dropped")} | {"dropped": report["dropped"]}}


def info(path: Pathish) -> list[dict]:
    """One row per motion: name, frames kept and original, joints (names), fps, duration, NaN share, quality means
    (``reproj_error_px`` weighted by the cameras used, so it is the mean over the observations triangulation
    used, as its report gives it), metadata, and the set's ``schema_version``."""
    rows = []
    with TeachingSet(path) as ts:
        version = ts.schema_version
        for name in ts.motion_names:
            s = ts.read_motion(name)
            rows.append({
                "motion": name, "frames": s.motion.n_frames, "original_frames": s.original_frames,
                "joints": list(s.motion.joint_names), "fps": s.motion.fps, "schema_version": version,
                "duration_s": s.original_frames / s.motion.fps,
                "missing_pct": 100.0 * float(np.isnan(s.motion.xyz).any(-1).mean()),
                "quality": quality_means(s.quality),
                "metadata": s.metadata,
            })
    return rows


def quality_means(quality: dict[str, np.ndarray]) -> dict[str, float]:
    """Mean of each ``(K, J)`` quality array over its finite cells; ``reproj_error_px`` (each cell a mean over the
    cameras used for that joint) weighted by ``cameras_used`` when the motion has it."""
    out = {}
    for key, value in quality.items():
        ok = np.isfinite(value)
        if not ok.any():
            continue
        weight = quality.get("cameras_used") if key == "reproj_error_px" else None
        if weight is not None and np.isfinite(weight[ok]).all() and weight[ok].sum() > 0:
            out[key] = float((value[ok] * weight[ok]).sum() / weight[ok].sum())
        else:
            out[key] = float(value[ok].mean())
    return out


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
            if np.all(np.diff(s.frame_index) == 1):          # consecutive frames: the jitter can be measured
                warn_jitter(name, s.motion, conf)
            motion, frame_index = dedup_motion(s.motion, conf, s.frame_index)
            local = np.searchsorted(s.frame_index, frame_index)
            quality = {k: v[local] for k, v in s.quality.items()}
            prov = dict(s.provenance, dedup={"threshold_mm": conf.dedup_threshold_mm, "parts": conf.dedup_parts})
            ts.replace_motion(StoredMotion(motion, frame_index, s.original_frames, prov, s.metadata, quality))
            kept[name] = motion.n_frames
    return kept


def validate(path: Pathish, needs=None, conf: TeachConfig | None = None) -> list[str]:
    """Check a teaching set's structure and every motion's content (:func:`teaching.validate.validate`); returns the
    findings, empty when the file is sound. ``needs``: joints every motion must have (None: the 12 limb joints)."""
    from teaching.validate import validate as check

    return check(path, tuple(needs) if needs is not None else needed_joints(8), None if conf is None else conf.checks)


def migrate(path: Pathish) -> tuple[int, int]:
    """Rewrite a teaching set in the current schema version (nothing else changes); ``(old, new)`` versions."""
    from teaching.teaching_set import SCHEMA_VERSION

    with TeachingSet(path) as ts:
        old = ts.schema_version
    if old != SCHEMA_VERSION:
        with TeachingSet(path, "a"):
            pass
    return old, SCHEMA_VERSION

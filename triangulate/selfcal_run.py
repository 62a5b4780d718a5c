"""The refine step of a run (``[refine] enabled = true``): calibration + the trials' 2D tracks -> a rig refined from
the subject, which every trial is then triangulated with.

Each trial is read as the triangulate step reads it (the person consistent across cameras, the sync offsets
applied), ``frames`` of it taken, and the trials' frames pooled over the joints they share; of more than
``max_frames`` pooled frames, that many evenly spaced ones are used (a warning says so). The cameras no trial
saw are written unchanged (with a warning). The refinement is :func:`triangulate.selfcal.refine_rig`, as
``mitori calibrate refine`` runs it. A degenerate input (too few frames, too little motion, a camera with too few
observations) or a fit that did not lower the error raises :class:`~base.errors.InputError` and nothing is
written: the run stops rather than triangulate with a rig that was meant to be refined and was not.

Outputs: the refined calibration TOML and ``report.json`` (each camera's rotation and centre change, the error
before and after; no timings, so that a rerun writes the same bytes).
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from base.arrays import evenly_spaced
from base.errors import InputError
from base.files import read_document, write_text_atomic
from capture.cameras.group import CameraGroup
from capture.keypoints import read_tracks
from triangulate.config import RefineConfig, SelfCalConfig
from triangulate.offsets import apply_offsets, load_offsets
from triangulate.people import choose_people
from triangulate.selfcal import SelfCalResult, change_table, refine_rig

log = logging.getLogger(__name__)


def pooled_tracks(cameras: CameraGroup, trials: Sequence[tuple[Path, Path | None]], frames: slice
                  ) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
    """The trials' 2D joints pooled along the frames, over the cameras of ``cameras`` any trial saw.

    Args:
        cameras: the rig (C cameras).
        trials: ``(tracks file, offsets.json or None)`` per trial.
        frames: the frames of each trial to use.

    Returns:
        ``(names, xy (C', F, J, 2), score (C', F, J))``: the C' cameras seen (calibration order), every trial's
        frames one after the other, the joints every trial has (the first trial's order); NaN / 0 where a trial
        lacks a camera.

    Raises:
        InputError: no frames left in a trial, no joint every trial has, fewer than 2 cameras seen.
    """
    read = []
    for tracks, offsets in trials:
        tr = read_tracks(tracks, cameras=cameras, choose_people=choose_people)
        if offsets is not None:
            tr = apply_offsets(tr, load_offsets(offsets), source=offsets)
        if tr.xy[:, frames].shape[1] == 0:
            raise InputError(f"refine.frames: no frames left of the {tr.xy.shape[1]} of {tracks}")
        read.append(tr)
    joints = [j for j in read[0].joint_names if all(j in tr.joint_names for tr in read[1:])]
    if not joints:
        raise InputError(f"refine.trials: no joint is in every trial ({', '.join(str(t) for t, _ in trials)})")
    seen = [n for n in cameras.names if any(n in tr.camera_names for tr in read)]
    if len(seen) < 2:
        raise InputError(f"refine: keypoints of at least 2 cameras are needed, the trials have {seen}")
    xy_parts, score_parts = [], []
    for tr in read:
        xy, score = tr.xy[:, frames], tr.score[:, frames]
        j_idx = [tr.joint_names.index(j) for j in joints]
        full_xy = np.full((len(seen), xy.shape[1], len(joints), 2), np.nan)
        full_score = np.zeros(full_xy.shape[:-1])
        for c, name in enumerate(seen):
            if name in tr.camera_names:
                k = tr.camera_names.index(name)
                full_xy[c], full_score[c] = xy[k][:, j_idx], score[k][:, j_idx]
        xy_parts.append(full_xy)
        score_parts.append(full_score)
    return tuple(seen), np.concatenate(xy_parts, 1), np.concatenate(score_parts, 1)


def merge_cameras(full: CameraGroup, part: CameraGroup) -> CameraGroup:
    """``full`` with the cameras of ``part`` replaced (by name)."""
    K, dist, poses = full.K.copy(), full.dist.copy(), full.cam_from_world.copy()
    for c, name in enumerate(part.names):
        i = full.index(name)
        K[i], dist[i], poses[i] = part.K[c], part.dist[c], part.cam_from_world[c]
    return CameraGroup(full.names, K, dist, poses, full.image_wh, full.fisheye)


def report_doc(result: SelfCalResult, conf: SelfCalConfig, *, timing: bool = True) -> dict:
    """The refinement as a JSON-safe dict: ok, message, config, size, and per camera the change and the error
    (``timing``: with the solve's wall time, which differs from run to run)."""
    doc = {"ok": result.ok, "message": result.message, "config": conf.model_dump(mode="json"),
           "observations": result.n_observations, "points": result.n_points}
    if timing:
        doc["seconds"] = result.seconds
    doc["cameras"] = [{"name": n, "rotation_change_deg": float(result.rotation_change_deg[c]),
                       "centre_change_mm": float(result.centre_change_mm[c]),
                       "focal_change": float(result.focal_change[c]), "before_px": float(result.before_px[c]),
                       "after_px": float(result.after_px[c])} for c, n in enumerate(result.cameras.names)]
    return doc


def describe_report(path: str | os.PathLike) -> str:
    """A refine report (:func:`main`'s ``report.json``) as the console shows it: the table and the message."""
    doc = read_document(path, "refine report", "json")
    cams = doc["cameras"]
    table = change_table([c["name"] for c in cams], *(np.array([c[k] for c in cams]) for k in (
        "rotation_change_deg", "centre_change_mm", "focal_change", "before_px", "after_px")))
    return f"{table}\n{doc['message']}"


def main(conf: RefineConfig, calibration: str | os.PathLike, trials: Sequence[tuple[Path, Path | None]],
         output: str | os.PathLike, report: str | os.PathLike) -> Path:
    """The refine step: write the refined calibration ``output`` and ``report`` (see the module docstring).

    Args:
        conf: the ``[refine]`` settings.
        calibration: the rig's calibration file (TOML or Qualisys ``.qca``).
        trials: ``(tracks .npz, offsets.json or None)`` of each trial the rig is refined from.
        output: the refined calibration TOML to write.
        report: the ``report.json`` to write.

    Raises:
        InputError: degenerate input or a failed refinement (one line, prefixed ``refine:``).
        FileNotFoundError, ConfigError: unreadable inputs.
    """
    cameras = CameraGroup.load(calibration)
    names, xy, score = pooled_tracks(cameras, trials, conf.frame_slice)
    keep = evenly_spaced(xy.shape[1], conf.max_frames or xy.shape[1])     # 0: all
    if len(keep) < xy.shape[1]:
        log.warning("refine: refining from %d of the %d frames, evenly spaced (refine.max_frames = %d; 0 uses "
                    "every frame)", len(keep), xy.shape[1], conf.max_frames)
        xy, score = xy[:, keep], score[:, keep]
    missing = [n for n in cameras.names if n not in names]
    if missing:
        log.warning("refine: no trial has keypoints of cameras %s: written unchanged", missing)
    settings = conf.solver_config
    try:
        result = refine_rig(cameras.subset(names), xy, score, settings)
    except InputError as exc:
        raise InputError(f"refine: {exc}") from None
    if not result.ok:
        raise InputError(f"refine: {result.message}; set refine.enabled = false to triangulate with "
                         f"{Path(calibration).name} as it is")
    doc = report_doc(result, settings, timing=False) | {
        "calibration": Path(calibration).name, "frames": conf.frames, "frames_used": int(xy.shape[1]),
        "unchanged_cameras": missing}
    Path(output).parent.mkdir(parents=True, exist_ok=True)
    merge_cameras(cameras, result.cameras).save(output, {"refined_from": Path(calibration).name,
                                                        "refine": result.message})
    write_text_atomic(report, json.dumps(doc, indent=2) + "\n")
    log.info("refine: %s; wrote %s", result.message, output)
    return Path(output)

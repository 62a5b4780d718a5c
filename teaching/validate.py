"""``mitori teach validate``: check a teaching set's structure and each motion's content.

Per motion (thresholds: the ``[teach.checks]`` table, :class:`teaching.config.ValidateConfig`):

- **joints**: every needed joint is there and missing (NaN) in at most ``max_missing_share`` of the frames;
- **bones**: each bone's length stays within ``bone_tolerance`` of its median over the motion (or within
  ``bone_floor_mm``, whichever is more) in all but ``max_bad_bone_share`` of the frames. Mislabelled joints (a
  BODY_25B file read as BODY_25, a marker map with two markers confused) make bones change length from frame to
  frame, and so does a poor reconstruction;
- **left/right**: the hip axis (left hip minus right hip) and the shoulder axis point the same way (less than 90
  degrees apart; a golf swing's separation is ~50) in all but ``max_flipped_share`` of the frames, and no
  left/right pair swaps labels between two frames (the labelled joints jump to where their twins were):
  legs or arms swapped for part of a clip;
- **frame rate**: ``min_fps`` <= fps <= ``max_fps``, and the 99th percentile joint speed at that rate is at most
  ``max_joint_speed_m_s`` (a rate stored too low, or a unit too large, makes a person impossibly fast);
- **jitter**: the limb joints' median frame-to-frame second difference is at most ``max_jitter_mm``;
- **quality**: each triangulation quality array is finite exactly where its joint is, and in range (cameras used
  >= 2, errors and uncertainties >= 0).
"""

from __future__ import annotations

import os

import numpy as np

from base.errors import InputError
from base.joints import COCO_BONES, EXTRA_JOINTS, LIMB_JOINTS
from teaching.config import TeachConfig, ValidateConfig
from teaching.dedup import jitter_mm
from teaching.names import lacking
from teaching.teaching_set import StoredMotion, TeachingSet

#: Bones checked for consistency: COCO's, plus the neck and pelvis where a motion has them.
BONES = COCO_BONES + (("neck", "left_shoulder"), ("neck", "right_shoulder"), ("pelvis", "left_hip"),
                      ("pelvis", "right_hip"))
_PAIRS = tuple((j, "right_" + j[5:]) for j in LIMB_JOINTS + EXTRA_JOINTS if j.startswith("left_"))


def _frames(stored: StoredMotion) -> tuple[np.ndarray, np.ndarray]:
    """``(xyz (K, J, 3), dt (K-1,) seconds between kept frames)``."""
    return stored.motion.xyz, np.diff(stored.frame_index) / stored.motion.fps


def missing_joints(stored: StoredMotion, needs, conf: ValidateConfig) -> list[str]:
    """Findings about needed joints that are absent or missing in too many frames."""
    m = stored.motion
    out = [f"lacks joints {lacking(m, needs)} that matching needs"] if lacking(m, needs) else []
    for j in needs:
        if j in m.joint_names:
            share = float(np.isnan(m.xyz[:, m.joint_names.index(j)]).any(-1).mean())
            if share > conf.max_missing_share:
                out.append(f"{j} is missing in {100 * share:.0f}% of frames (limit "
                           f"{100 * conf.max_missing_share:.0f}%)")
    return out


def bone_findings(stored: StoredMotion, conf: ValidateConfig) -> list[str]:
    """Bones whose length is inconsistent in too many frames."""
    m, out = stored.motion, []
    for a, b in BONES:
        if a not in m.joint_names or b not in m.joint_names:
            continue
        length = np.linalg.norm(m.joint(a) - m.joint(b), axis=-1)
        length = length[np.isfinite(length)]
        if length.size < 3 or np.median(length) <= 0:
            continue
        median = np.median(length)
        off = np.abs(length - median) > max(conf.bone_tolerance * median, conf.bone_floor_mm / 1000.0)
        if off.mean() > conf.max_bad_bone_share:
            out.append(f"bone {a}-{b} is off its median length {1000 * np.median(length):.0f} mm by more than "
                       f"{100 * conf.bone_tolerance:.0f}% in {100 * off.mean():.0f}% of frames (limit "
                       f"{100 * conf.max_bad_bone_share:.0f}%): mislabelled joints, or a poor reconstruction?")
    return out


def _frame_list(frames: np.ndarray) -> str:
    shown = ", ".join(str(int(f)) for f in frames[:8])
    return shown + (f", ... ({len(frames)} in all)" if len(frames) > 8 else "")


def side_findings(stored: StoredMotion, conf: ValidateConfig) -> list[str]:
    """Left/right consistency: hips against shoulders, and label swaps between consecutive kept frames."""
    m, out = stored.motion, []
    names = m.joint_names
    if all(j in names for j in ("left_hip", "right_hip", "left_shoulder", "right_shoulder")):
        hips = m.joint("left_hip") - m.joint("right_hip")
        shoulders = m.joint("left_shoulder") - m.joint("right_shoulder")
        dot = np.einsum("fk,fk->f", hips, shoulders)
        ok = np.isfinite(dot)
        flipped = ok & (dot < 0)
        if ok.any() and flipped.sum() / ok.sum() > conf.max_flipped_share:
            out.append(f"the hip axis points against the shoulder axis in {int(flipped.sum())} frames ("
                       f"{_frame_list(stored.frame_index[flipped])}): legs or arms swapped left/right there?")
    swaps = label_swaps(m.xyz, names)
    if len(swaps) > conf.max_label_swaps:
        where = "; ".join(f"{pair} at frame {int(stored.frame_index[f])}" for pair, f in swaps[:6])
        out.append(f"{len(swaps)} left/right label swaps (a joint continues as its twin): {where}"
                   + (" ..." if len(swaps) > 6 else ""))
    return out


def label_swaps(xyz: np.ndarray, joint_names) -> list[tuple[str, int]]:
    """``[(joint pair, frame)]`` where a left/right pair swaps labels between frame ``f - 1`` and ``f``.

    A swap: reading the pair swapped moves both joints less than half as far as reading it as labelled, and the
    labelled reading moves them by more than a third of their separation (so two joints at one place, or a pair
    barely moving, never count).
    """
    out = []
    for left, right in _PAIRS:
        if left not in joint_names or right not in joint_names:
            continue
        a, b = xyz[:, joint_names.index(left)], xyz[:, joint_names.index(right)]
        plain = np.linalg.norm(a[1:] - a[:-1], axis=-1) + np.linalg.norm(b[1:] - b[:-1], axis=-1)
        swapped = np.linalg.norm(a[1:] - b[:-1], axis=-1) + np.linalg.norm(b[1:] - a[:-1], axis=-1)
        apart = np.linalg.norm(a[:-1] - b[:-1], axis=-1)
        with np.errstate(invalid="ignore"):
            hit = (swapped < 0.5 * plain) & (plain > 2 / 3 * apart)
        out += [(f"{left}/{right}", int(f) + 1) for f in np.flatnonzero(hit)]
    return sorted(out, key=lambda s: s[1])


def rate_findings(stored: StoredMotion, conf: ValidateConfig) -> list[str]:
    """Frame rate out of range, or a person moving impossibly fast at it; jitter beyond the limit."""
    m, out = stored.motion, []
    if not conf.min_fps <= m.fps <= conf.max_fps:
        out.append(f"frame rate {m.fps:g} fps is outside {conf.min_fps:g}-{conf.max_fps:g}")
    xyz, dt = _frames(stored)
    if len(dt):
        speed = np.linalg.norm(np.diff(xyz, axis=0), axis=-1) / dt[:, None]
        speed = speed[np.isfinite(speed)]
        p99 = float(np.percentile(speed, 99)) if speed.size else 0.0
        if p99 > conf.max_joint_speed_m_s:
            out.append(f"joints move at {p99:.1f} m/s (99th percentile) at {m.fps:g} fps, beyond "
                       f"{conf.max_joint_speed_m_s:g} m/s: is the frame rate too low, or the units too large?")
    limbs = [j for j in LIMB_JOINTS if j in m.joint_names]
    consecutive = np.all(dt * m.fps == 1) if len(dt) else False
    if len(limbs) == len(LIMB_JOINTS) and consecutive and m.n_frames >= 3:
        jitter = jitter_mm(m.xyz, m.joint_names)
        if jitter > conf.max_jitter_mm:
            out.append(f"limb joints jitter by {jitter:.0f} mm per frame (median second difference; limit "
                       f"{conf.max_jitter_mm:g} mm): smooth the motion (mitori triangulate --smooth)")
    return out


_QUALITY_MIN = {"cameras_used": 2.0, "reproj_error_px": 0.0, "uncertainty_mm": 0.0}


def quality_findings(stored: StoredMotion) -> list[str]:
    """Quality arrays finite exactly where their joints are, and within range."""
    finite = np.isfinite(stored.motion.xyz).all(-1)
    out = []
    for key, value in sorted(stored.quality.items()):
        known = np.isfinite(value) & ~((key == "cameras_used") & (value == 0))
        if np.any(known & ~finite):
            out.append(f"quality {key!r} has values where the joint is missing ({int((known & ~finite).sum())} cells)")
        low = _QUALITY_MIN.get(key)
        if low is not None and np.any(value[known & finite] < low):
            out.append(f"quality {key!r} has values below {low:g} where the joint was reconstructed")
    return out


def check_motion(stored: StoredMotion, needs, conf: ValidateConfig) -> list[str]:
    """Every content finding of one stored motion (see the module docstring)."""
    return (missing_joints(stored, needs, conf) + bone_findings(stored, conf) + side_findings(stored, conf)
            + rate_findings(stored, conf) + quality_findings(stored))


def validate(path: str | os.PathLike, needs=LIMB_JOINTS, conf: ValidateConfig | None = None) -> list[str]:
    """Check a teaching set's structure and every motion's content; returns the findings (empty: sound).

    Args:
        path: the teaching set.
        needs: joints every motion must have (default: the 12 limb joints, what matching with 8 parts needs).
        conf: the thresholds (None: the ``[teach.checks]`` defaults).

    Raises:
        FileNotFoundError, InputError: the file cannot be opened as a teaching set at all.
    """
    conf = TeachConfig().checks if conf is None else conf
    problems = []
    with TeachingSet(path) as ts:
        for name in ts.motion_names:
            try:
                s = ts.read_motion(name)
            except InputError as exc:
                problems.append(exc.detail)
                continue
            if not np.isfinite(s.motion.xyz).any():
                problems.append(f"motion {name!r}: no finite joints")
                continue
            if np.any(np.diff(s.frame_index) <= 0) or (len(s.frame_index) and (
                    s.frame_index[0] < 0 or s.frame_index[-1] >= s.original_frames)):
                problems.append(f"motion {name!r}: frame_index is not increasing within 0..{s.original_frames - 1}")
                continue
            problems += [f"motion {name!r}: {f}" for f in check_motion(s, needs, conf)]
        if not ts.motion_names:
            problems.append("teaching set holds no motions")
    return problems

"""Body axes and duplicate-pose removal (paper §3.2 and §4.1)."""

from __future__ import annotations

import logging

import numpy as np

from base.errors import ShapeError
from base.joints import PARTS_8, LimbPart, Skeleton

log = logging.getLogger(__name__)


def body_axes(xyz: np.ndarray, joint_names, parts: tuple[LimbPart, ...] = PARTS_8) -> np.ndarray:
    """Each part's body axis, the segment between its two joints.

    Args:
        xyz: ``(F, J, 3)`` joints, metres.
        joint_names: ``(J,)`` names.
        parts: the limb parts.

    Returns:
        ``(F, P, 2, 3)`` (proximal, distal) endpoints per frame and part.
    """
    xyz = np.asarray(xyz, dtype=float)
    if xyz.ndim != 3 or xyz.shape[1:] != (len(joint_names), 3):
        raise ShapeError("xyz", f"(F, {len(joint_names)}, 3)", xyz.shape)
    idx = Skeleton(tuple(joint_names), ()).part_indices(parts)
    return xyz[:, idx]


def remove_duplicates(xyz: np.ndarray, joint_names, threshold_m: float,
                      parts: tuple[LimbPart, ...] = PARTS_8) -> np.ndarray:
    """Indices of the frames kept by duplicate removal (paper §4.1).

    Walking through the frames, a frame is a duplicate, and dropped, when every part moved less than
    ``threshold_m`` from the last kept frame. A part's displacement is the larger of its two endpoints'
    displacements: the most any point of the segment moved, since points between move by the interpolated
    amount. The first frame is always kept. A frame with a missing (NaN) part joint is kept (it cannot be
    shown to be a duplicate), and so is the frame after it. Removing duplicates from the kept frames again keeps them
    all (idempotent).

    Args:
        xyz: ``(F, J, 3)`` joints, metres.
        joint_names: ``(J,)`` names; must contain every part's joints.
        threshold_m: displacement threshold, metres; 0 keeps every frame.
        parts: the parts compared.

    Returns:
        ``(K,)`` increasing original frame indices of the kept frames.
    """
    axes = body_axes(xyz, joint_names, parts)                         # (F, P, 2, 3)
    if threshold_m <= 0 or len(axes) == 0:
        return np.arange(len(axes))
    kept = [0]
    for f in range(1, len(axes)):  # sequential by definition: each test is against the last kept frame
        moved = np.linalg.norm(axes[f] - axes[kept[-1]], axis=-1).max()
        if not moved < threshold_m:  # NaN compares False: kept
            kept.append(f)
    return np.array(kept, dtype=int)


def jitter_mm(xyz: np.ndarray, joint_names, parts: tuple[LimbPart, ...] = PARTS_8) -> float:
    """Median frame-to-frame second difference of the parts' joints, mm: how much they jump about.

    For white noise of sigma per coordinate it is ~3.8 sigma; for smooth motion the acceleration times the frame
    time squared (10 m/s^2 at 60 fps: 2.8 mm). NaN when fewer than 3 frames have the joints.

    Args:
        xyz: ``(F, J, 3)`` joints, metres, consecutive frames.
        joint_names: ``(J,)`` names; must contain every part's joints.
        parts: the parts whose joints are measured.
    """
    axes = body_axes(xyz, joint_names, parts)
    second = np.linalg.norm(np.diff(axes, 2, axis=0), axis=-1)
    second = second[np.isfinite(second)]
    return float(1000.0 * np.median(second)) if second.size else float("nan")


def warn_jitter(name: str, motion, dedup) -> None:
    """Log a warning when ``motion`` (consecutive frames) jitters by more than half the ``dedup`` threshold:
    duplicate removal then keeps frames because of noise, not motion."""
    if dedup is None or dedup.dedup_threshold_mm <= 0 or motion.n_frames < 3:
        return
    from base.joints import parts_for

    jitter = jitter_mm(motion.xyz, motion.joint_names, parts_for(dedup.dedup_parts))
    if jitter > 0.5 * dedup.dedup_threshold_mm:
        log.warning("motion %r: its joints jitter by %.0f mm per frame (median second difference), too much for "
                    "duplicate removal at %g mm to tell still frames from noise; smooth the motion first "
                    "(mitori triangulate --smooth, or [triangulate] filter)", name, jitter, dedup.dedup_threshold_mm)

"""Which joints a teaching-set motion has and needs: canonical names (plus named extras), and the joints the
matching parts need.

A teaching set holds each motion's own joints: any subset of the canonical vocabulary
(:data:`base.joints.CANONICAL_ORDER`) plus extras a joint map names, NaN where a joint is missing in a frame. A
motion is accepted when it has every joint the parts to be matched (and compared by duplicate removal) need,
each with a finite position in some frame.
"""

from __future__ import annotations

import logging

import numpy as np

from base.joints import LIMB_JOINTS, parts_for
from triangulate.formats_mapping import JointMap, apply_joint_map
from triangulate.motion import Motion3D

log = logging.getLogger(__name__)


def needed_joints(*parts) -> tuple[str, ...]:
    """The joints of the given part sets (each ``4``, ``8``, ``"all"`` or a tuple of ``LimbPart``), limb joints
    first in :data:`base.joints.LIMB_JOINTS` order."""
    names = {j for p in parts for part in parts_for(p) for j in (part.proximal, part.distal)}
    return tuple(j for j in LIMB_JOINTS if j in names) + tuple(sorted(names - set(LIMB_JOINTS)))


def lacking(motion: Motion3D, needs) -> list[str]:
    """The joints of ``needs`` that ``motion`` does not have, or has as NaN in every frame, in ``needs`` order."""
    have = {n for i, n in enumerate(motion.joint_names) if np.isfinite(motion.xyz[:, i]).all(-1).any()}
    return [j for j in needs if j not in have]


def check_needed(motion: Motion3D, needs, why: str = "matching", dropped=()) -> None:
    """ValueError naming exactly the joints of ``needs`` that ``motion`` lacks (see :func:`lacking`).

    Args:
        motion: the motion, joints already named (:func:`name_joints`).
        needs: the joints required.
        why: what needs them, for the message (``"matching with 8 parts"``).
        dropped: source joints that were not kept (no canonical name): the hint names them, since one of them
            may be a missing joint under another name.
    """
    missing = lacking(motion, needs)
    if not missing:
        return
    absent = [j for j in missing if j not in motion.joint_names]
    hint = (f"; it dropped joints without a canonical name, {list(dropped)}: if one of them is a missing joint, "
            "map it (--map SRC=JOINT or a joint map file)" if dropped else "")
    nan = [j for j in missing if j not in absent]
    raise ValueError(f"motion {motion.name!r} lacks joints {missing} that {why} needs"
                     + (f" ({nan} are NaN in every frame)" if nan else "")
                     + f"; it has {list(motion.joint_names)}{hint}")


def name_joints(motion: Motion3D, mapping: dict[str, str] | JointMap | None = None,
                needs=None, why: str = "matching") -> Motion3D:
    """``motion`` with its joints named canonically (or by ``mapping``), the others dropped, and ``needs`` checked.

    Args:
        motion: any joint names (``LShoulder``, ``L_Knee``, ``left_knee``, markers).
        mapping: ``{source: joint}`` renames or a :class:`~triangulate.formats_mapping.JointMap`.
        needs: joints the motion must have (None: no check).
        why: what needs them, for the message.

    Raises:
        InputError: a mapping source the motion lacks, two joints with one name. ValueError: a needed joint lacking.
    """
    joint_map = mapping if isinstance(mapping, JointMap) else JointMap.from_pairs(mapping or {})
    named, report = apply_joint_map(motion, joint_map)
    if needs is not None:
        check_needed(named, needs, why, report["dropped"])
    return named


def map_joints(motion: Motion3D, target: tuple[str, ...] | None = None, mapping: dict[str, str] | None = None
               ) -> Motion3D:
    """:func:`name_joints`, then (with ``target``) exactly the ``target`` joints in that order, NaN where absent."""
    named = name_joints(motion, mapping)
    if target is None:
        return named
    xyz = np.full((named.n_frames, len(target), 3), np.nan)
    for i, joint in enumerate(target):
        if joint in named.joint_names:
            xyz[:, i] = named.xyz[:, named.joint_names.index(joint)]
    return Motion3D(xyz, tuple(target), named.fps, named.name)

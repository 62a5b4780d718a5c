"""Joint-name mapping: bring a motion file's joint names onto the canonical (COCO) names of a teaching set."""

from __future__ import annotations

import logging

import numpy as np

from base.joints import COCO17, canonical_name
from triangulate.motion import Motion3D

log = logging.getLogger(__name__)


def joint_order(names: tuple[str, ...], target: tuple[str, ...], mapping: dict[str, str] | None = None,
                what: str = "motion") -> np.ndarray:
    """``(len(target),)`` positions in ``names`` of each target joint.

    Each source name is mapped by ``mapping`` when listed there, else kept when it is a target name, else by
    :func:`canonical_name`. Source joints the target does not have are dropped (logged).

    Raises:
        ValueError: a mapping key not in ``names``, a target joint missing, or two joints mapped onto one name.
    """
    mapping = mapping or {}
    unknown = sorted(set(mapping) - set(names))
    if unknown:
        raise ValueError(f"mapping names joints the {what} does not have: {unknown}; it has {list(names)}")
    renamed = [mapping.get(n, n if n in target else canonical_name(n)) for n in names]
    twice = sorted({n for n in renamed if renamed.count(n) > 1 and n in target})
    if twice:
        raise ValueError(f"several joints of {what} map onto {twice}")
    missing = [n for n in target if n not in renamed]
    if missing:
        raise ValueError(f"{what} lacks joints {missing} (after mapping its names {list(names)}); "
                         "give a mapping such as LShoulder=left_shoulder")
    dropped = [src for src, n in zip(names, renamed) if n not in target]
    if dropped:
        log.info("%s: dropping joints the teaching set does not use: %s", what, dropped)
    return np.array([renamed.index(n) for n in target], dtype=int)


def map_joints(motion: Motion3D, target: tuple[str, ...] | None = None, mapping: dict[str, str] | None = None
               ) -> Motion3D:
    """Rename and reorder ``motion``'s joints onto ``target`` (default: the canonical COCO-17 names);
    see :func:`joint_order`."""
    target = tuple(target or COCO17)
    order = joint_order(motion.joint_names, target, mapping, f"motion {motion.name!r}")
    return Motion3D(motion.xyz[:, order], target, motion.fps, motion.name)

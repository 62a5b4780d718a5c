"""Joint maps: a motion file's markers or joints onto the canonical joints, a joint centre as the mean of markers.

A joint map is a TOML file (``docs/mocap_import.md``; an example for Pose2Sim's TRC is
``configs/joint_map_pose2sim_trc.toml``)::

    up = "y"            # optional: the file's up axis (x, y, z, -x, -y, -z); default: detected from the body
    units = "mm"        # optional: units where the file states none (BVH; TRC without Units): m, cm, mm, in, ft
                        # or metres per unit
    [joints]
    left_knee = ["LKNE", "LKNM"]      # a joint centre: the mean of the lateral and medial knee markers
    left_shoulder = "LSHO"            # a joint: one marker
    pelvis = ["LASI", "RASI", "LPSI", "RPSI"]
    spine = "T10"                     # a named extra: any name, kept because the map names it

A mapped joint is NaN in a frame where any of its markers is (a mean of the remaining markers would move the
centre by half the marker spacing). The motion's other joints are kept when their names are spellings of the
canonical vocabulary (:func:`base.joints.canonical_name`: ``LShoulder``, ``L_Knee``, ``RBigToe``), and dropped
otherwise; a marker used by the map is not kept on its own.
"""

from __future__ import annotations

import logging
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field

from base.config import StageConfig, validate_table
from base.errors import InputError
from base.files import read_document
from base.joints import CANONICAL_ORDER, canonical_name
from triangulate.motion import Motion3D

log = logging.getLogger(__name__)


class _JointMapFile(StageConfig):
    """The joint-map TOML file."""

    up: Literal["x", "y", "z", "-x", "-y", "-z"] | None = Field(None, description="the file's up axis")
    units: str | float | None = Field(None, description="units where the file states none, or metres per unit")
    joints: dict[str, str | list[str]] = Field(default_factory=dict, description="joint = marker or [markers]")


@dataclass(frozen=True)
class JointMap:
    """Which source joints (markers) make each joint: ``joints[name]`` is the mean of those sources.

    Attributes:
        joints: ``{joint: (source, ...)}``, in the order given.
        up, units: the file's up axis and units when the map gives them (None: detected or stated by the file).
        origin: where the map came from, for messages (a file name, ``--map``).
    """

    joints: dict[str, tuple[str, ...]] = field(default_factory=dict)
    up: str | None = None
    units: str | float | None = None
    origin: str = "joint map"

    @classmethod
    def load(cls, path: str | os.PathLike) -> "JointMap":
        """Read a joint-map TOML file.

        Raises:
            FileNotFoundError: no such file. ConfigError: bad TOML, unknown keys, empty names, a marker listed
            twice for one joint (names the file).
        """
        from base.errors import ConfigError

        doc = validate_table(_JointMapFile, read_document(path, "joint map", "toml", ConfigError), path)
        joints = {k: (v,) if isinstance(v, str) else tuple(v) for k, v in doc.joints.items()}
        problem = _problem(joints)
        if problem:
            raise ConfigError(problem, path)
        return cls(joints, doc.up, doc.units, Path(path).name)

    @classmethod
    def from_pairs(cls, pairs: dict[str, str], origin: str = "--map") -> "JointMap":
        """``{source: joint}`` pairs (``--map LShoulder=left_shoulder``) as a map of one source per joint."""
        joints: dict[str, tuple[str, ...]] = {}
        for source, joint in pairs.items():
            if joint in joints:
                raise InputError(f"{origin}: {joints[joint][0]!r} and {source!r} are both mapped to {joint!r}")
            joints[joint] = (source,)
        problem = _problem(joints)
        if problem:
            raise InputError(f"{origin}: {problem}")
        return cls(joints, origin=origin)

    def over(self, base: "JointMap | dict[str, str] | None") -> "JointMap":
        """This map, completed by ``base`` (``{joint: source}`` or a map) where it names neither joint nor source."""
        base = base.joints if isinstance(base, JointMap) else {k: (v,) for k, v in (base or {}).items()}
        used = {s for sources in self.joints.values() for s in sources}
        extra = {j: s for j, s in base.items() if j not in self.joints and not used & set(s)}
        return JointMap(dict(self.joints) | extra, self.up, self.units, self.origin)


def _problem(joints: dict[str, tuple[str, ...]]) -> str | None:
    if any(not j.strip() for j in joints) or any(not s or not all(x.strip() for x in s) for s in joints.values()):
        return "joint and marker names must not be empty"
    twice = next((j for j, s in joints.items() if len(set(s)) != len(s)), None)
    return f"joint {twice!r} lists a marker twice" if twice else None


def is_named(names) -> bool:
    """Whether joint names are already as a teaching set stores them: each canonical, or a lower-case named extra
    (``head``, ``left_clavicle``) that spells no canonical joint the motion lacks."""
    names = tuple(names)
    return all(n in CANONICAL_ORDER or (re.fullmatch(r"[a-z][a-z0-9_]*", n) is not None and
                                        (canonical_name(n) == n or canonical_name(n) in names)) for n in names)


def vocabulary_order(names: list[str]) -> list[str]:
    """Canonical joints in vocabulary order, then named extras in the order given."""
    rank = {n: i for i, n in enumerate(CANONICAL_ORDER)}
    return sorted(names, key=lambda n: (0, rank[n]) if n in rank else (1, names.index(n)))


def apply_joint_map(motion: Motion3D, joint_map: JointMap | None = None, what: str | None = None
                    ) -> tuple[Motion3D, dict]:
    """The motion's joints as the map and the canonical vocabulary name them (see the module docstring).

    Args:
        motion: ``(F, J, 3)`` any units, source joint names.
        joint_map: the map (None: names are only recognised as spellings of canonical joints).
        what: the motion, for messages (default ``motion '<name>'``).

    Returns:
        The motion with the kept joints (canonical ones in vocabulary order, then the map's extras), and a report
        ``{"joints_from": {joint: [sources]}, "dropped": [source names]}``.

    Raises:
        InputError: the map names sources the motion lacks, or two sources end up as one joint.
    """
    what = what or f"motion {motion.name!r}"
    joint_map = joint_map or JointMap()
    names = motion.joint_names
    missing = sorted({s for sources in joint_map.joints.values() for s in sources} - set(names))
    if missing:
        raise InputError(f"{joint_map.origin} names markers {what} does not have: {missing}; it has {list(names)}")
    used = {s for sources in joint_map.joints.values() for s in sources}
    sources = {j: list(s) for j, s in joint_map.joints.items()}
    dropped = []
    for name in names:
        if name in used:
            continue
        joint = name if name in CANONICAL_ORDER else canonical_name(name)
        if joint != name and joint in names:          # "head" beside a "head_top": the exact name is that joint
            joint = name
        if joint not in CANONICAL_ORDER:
            dropped.append(name)
        elif joint in sources:
            raise InputError(f"several joints of {what} are {joint!r}: {sources[joint] + [name]}; map one of them "
                             "to another name")
        else:
            sources[joint] = [name]
    order = vocabulary_order(list(sources))
    xyz = np.stack([_mean_of(motion, sources[j]) for j in order], axis=1) if order else motion.xyz[:, :0]
    if dropped:
        log.info("%s: dropping joints that are neither canonical nor named in the joint map: %s", what, dropped)
    report = {"joints_from": {j: sources[j] for j in order}, "dropped": dropped}
    return Motion3D(xyz, tuple(order), motion.fps, motion.name), report


def _mean_of(motion: Motion3D, sources: list[str]) -> np.ndarray:
    """``(F, 3)`` mean of the named source joints; NaN in a frame where any of them is NaN."""
    return motion.xyz[:, [motion.joint_names.index(s) for s in sources]].mean(axis=1)

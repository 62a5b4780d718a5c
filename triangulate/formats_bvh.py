"""BVH (Biovision Hierarchy) motion files: parse, forward kinematics to joint centres, common skeleton namings.

Our own small parser rather than a BVH package: the maintained readers either pin exact versions of two other
packages (bvhio: ``pyglm==2.8.2``, ``spatial-transform==1.3.3``) and walk the joints as Python objects frame by
frame, or are young and renaming their API between minor versions (pybvh 0.x); the format itself is a page of
grammar, and owning the parser gives one clear error per malformed or truncated file, naming the line.

Conventions (those of the format as the common exporters write it):

- A joint's local rotation is the product of its rotation channels in the order listed:
  ``CHANNELS 3 Zrotation Xrotation Yrotation`` is ``R = Rz Rx Ry`` (degrees), i.e. intrinsic Z-X-Y.
- A joint's translation from its parent is its ``OFFSET``; position channels, where a joint has them (always the
  root, every joint in some exporters), replace the offset's coordinates they name.
- World position ``p_j = p_parent + R_parent p_offset``; ``R_j = R_parent R_local``. An ``End Site`` is a point at
  its offset in its joint's frame, named ``<joint>_end``.
- Units and up axis are not stated by the format (y up is customary): see :mod:`triangulate.formats_axes`.

Skeleton namings mapped onto the canonical joints (a ``prefix:`` such as ``mixamorig:`` is dropped first):

| canonical | Mixamo, CMU, LAFAN1 | Biovision classic | Blender rigify |
|---|---|---|---|
| pelvis | Hips | Hips | pelvis |
| left_shoulder | LeftArm | LeftShoulder | upper_arm.L |
| left_elbow | LeftForeArm | LeftElbow | forearm.L |
| left_wrist | LeftHand | LeftWrist | hand.L, or the end site of forearm.L |
| left_hip | LeftUpLeg | LeftHip | thigh.L |
| left_knee | LeftLeg | LeftKnee | shin.L |
| left_ankle | LeftFoot | LeftAnkle | foot.L |
| neck | Neck | Neck | neck |

and named extras ``head`` (the head joint, at the skull base), ``head_top`` (``HeadTop_End`` or the head's end
site), ``left_clavicle`` (``LeftShoulder`` when a ``LeftArm`` follows it, ``LeftCollar``, ``shoulder.L``),
``left_toe`` (``LeftToeBase``, ``LeftToe``, ``toe.L``); right likewise. Other joints keep their file names.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from base.errors import InputError
from triangulate.motion import Motion3D

_SIDED = {  # lower-case base name (separators dropped) -> canonical joint without its side
    "collar": "clavicle", "clavicle": "clavicle", "shoulder": "shoulder",
    "arm": "shoulder", "uparm": "shoulder", "upperarm": "shoulder",
    "forearm": "elbow", "lowarm": "elbow", "lowerarm": "elbow", "elbow": "elbow",
    "hand": "wrist", "wrist": "wrist",
    "upleg": "hip", "upperleg": "hip", "thigh": "hip", "hip": "hip",
    "leg": "knee", "lowleg": "knee", "lowerleg": "knee", "shin": "knee", "calf": "knee", "knee": "knee",
    "foot": "ankle", "ankle": "ankle",
    "toebase": "toe", "toe": "toe", "toes": "toe",
}
_CENTRAL = {"hips": "pelvis", "hip": "pelvis", "pelvis": "pelvis", "neck": "neck", "head": "head",
            "headtopend": "head_top", "headtop": "head_top", "headend": "head_top"}
_WORD = re.compile(r"^(left|right)[_.\- ]?(?=.)", re.IGNORECASE)      # LeftForeArm, left_knee, RIGHT.HIP
_LETTER = re.compile(r"^([LR])(?=[A-Z])|^([LRlr])[_.\- ](?=.)")        # LKnee, L_Knee, r.knee (not LowerBack)
_SUFFIX = re.compile(r"[_.\- ](l|r|left|right)$", re.IGNORECASE)        # thigh.L, knee_r


@dataclass(frozen=True, eq=False)
class BvhSkeleton:
    """The hierarchy of a BVH file. J joints in file order (a parent before its children), E end sites.

    Attributes:
        names: ``(J,)`` joint names as written.
        parents: ``(J,)`` index of each joint's parent, -1 for the root.
        offsets: ``(J, 3)`` offsets from the parent, file units.
        channels: ``(J,)`` tuples of channel names (``"Xposition"``, ``"Zrotation"``, ...).
        end_parents: ``(E,)`` joint each end site belongs to; end_offsets ``(E, 3)``, file units.
    """

    names: tuple[str, ...]
    parents: tuple[int, ...]
    offsets: np.ndarray
    channels: tuple[tuple[str, ...], ...]
    end_parents: tuple[int, ...]
    end_offsets: np.ndarray

    @property
    def n_channels(self) -> int:
        return sum(len(c) for c in self.channels)

    @property
    def point_names(self) -> tuple[str, ...]:
        """``(J + E,)`` names of the forward-kinematics points: the joints, then ``<joint>_end`` per end site."""
        return self.names + tuple(f"{self.names[p]}_end" for p in self.end_parents)


_CHANNELS = {f"{a}{k}" for a in "XYZ" for k in ("position", "rotation")}


class _Lines:
    """The file's non-empty lines as token lists, with their line numbers, for error messages."""

    def __init__(self, text: str, path):
        self.rows = [(i + 1, ln.split()) for i, ln in enumerate(text.splitlines()) if ln.strip()]
        self.at, self.path = 0, path

    def next(self, what: str) -> tuple[int, list[str]]:
        if self.at >= len(self.rows):
            raise InputError(f"truncated BVH file: expected {what}, reached the end", self.path)
        self.at += 1
        return self.rows[self.at - 1]

    def fail(self, line: int, message: str):
        raise InputError(f"line {line}: {message}", self.path)


def _floats(lines: _Lines, line: int, cells, n: int, what: str) -> np.ndarray:
    if len(cells) != n:
        lines.fail(line, f"{what} needs {n} numbers, found {len(cells)}")
    try:
        return np.array([float(c) for c in cells])
    except ValueError:
        lines.fail(line, f"{what} has a non-numeric value in {cells}")


def _parse_joint(lines: _Lines, name: str, parent: int, out: dict) -> None:
    """One ``ROOT``/``JOINT`` block (after its name line), recursively."""
    line, tokens = lines.next("'{'")
    if tokens != ["{"]:
        lines.fail(line, f"expected '{{' after joint {name!r}, found {' '.join(tokens)!r}")
    index = len(out["names"])
    out["names"].append(name)
    out["parents"].append(parent)
    out["offsets"].append(None)
    out["channels"].append(())
    while True:
        line, tokens = lines.next(f"'}}' closing joint {name!r}")
        key = tokens[0].upper()
        if key == "OFFSET":
            out["offsets"][index] = _floats(lines, line, tokens[1:], 3, "OFFSET")
        elif key == "CHANNELS":
            count = int(tokens[1]) if len(tokens) > 1 and tokens[1].isdigit() else -1
            if count != len(tokens) - 2 or not set(tokens[2:]) <= _CHANNELS:
                lines.fail(line, f"CHANNELS must give a count and that many of {sorted(_CHANNELS)}")
            out["channels"][index] = tuple(tokens[2:])
        elif key == "JOINT" and len(tokens) >= 2:
            _parse_joint(lines, " ".join(tokens[1:]), index, out)
        elif key == "END" and len(tokens) == 2 and tokens[1].upper() == "SITE":
            _parse_end(lines, index, out)
        elif tokens == ["}"]:
            break
        else:
            lines.fail(line, f"unexpected {' '.join(tokens)!r} in joint {name!r}")
    if out["offsets"][index] is None:
        lines.fail(line, f"joint {name!r} has no OFFSET")


def _parse_end(lines: _Lines, parent: int, out: dict) -> None:
    line, tokens = lines.next("'{' of an End Site")
    offset = None
    while tokens != ["}"]:
        if tokens[0].upper() == "OFFSET":
            offset = _floats(lines, line, tokens[1:], 3, "OFFSET")
        elif tokens != ["{"]:
            lines.fail(line, f"unexpected {' '.join(tokens)!r} in an End Site")
        line, tokens = lines.next("'}' closing an End Site")
    if offset is None:
        lines.fail(line, "End Site has no OFFSET")
    out["end_parents"].append(parent)
    out["end_offsets"].append(offset)


def parse_bvh(path: str | os.PathLike) -> tuple[BvhSkeleton, np.ndarray, float]:
    """Read a BVH file.

    Returns:
        The skeleton, the channel values ``(F, n_channels)`` (file units and degrees, in hierarchy order) and the
        frame rate (1 / ``Frame Time``).

    Raises:
        FileNotFoundError: no such file.
        InputError: malformed or truncated (names the file and line).
    """
    if not Path(path).is_file():
        raise FileNotFoundError(f"{path}: BVH file not found")
    lines = _Lines(Path(path).read_text(encoding="utf-8", errors="replace"), path)
    if not lines.rows:
        raise InputError("empty file, not a BVH hierarchy and motion", path)
    line, tokens = lines.next("HIERARCHY")
    if tokens != ["HIERARCHY"]:
        lines.fail(line, "not a BVH file (it must start with HIERARCHY)")
    line, tokens = lines.next("ROOT")
    if tokens[0].upper() != "ROOT" or len(tokens) < 2:
        lines.fail(line, f"expected ROOT <name>, found {' '.join(tokens)!r}")
    out = {k: [] for k in ("names", "parents", "offsets", "channels", "end_parents", "end_offsets")}
    _parse_joint(lines, " ".join(tokens[1:]), -1, out)
    skeleton = BvhSkeleton(tuple(out["names"]), tuple(out["parents"]), np.array(out["offsets"]),
                           tuple(out["channels"]), tuple(out["end_parents"]),
                           np.array(out["end_offsets"]).reshape(-1, 3))
    if len(set(skeleton.names)) != len(skeleton.names):
        raise InputError(f"joint names repeat in the hierarchy: {list(skeleton.names)}", path)
    values, fps = _parse_motion(lines, skeleton.n_channels)
    return skeleton, values, fps


def _parse_motion(lines: _Lines, n_channels: int) -> tuple[np.ndarray, float]:
    line, tokens = lines.next("MOTION")
    if tokens != ["MOTION"]:
        lines.fail(line, f"expected MOTION after the hierarchy, found {' '.join(tokens)!r}")
    line, tokens = lines.next("Frames:")
    if tokens[:1] != ["Frames:"] or len(tokens) != 2 or not tokens[1].isdigit():
        lines.fail(line, "expected 'Frames: <count>'")
    frames = int(tokens[1])
    line, tokens = lines.next("Frame Time:")
    try:
        frame_time = float(tokens[2]) if tokens[:2] == ["Frame", "Time:"] and len(tokens) == 3 else -1.0
    except ValueError:
        frame_time = -1.0
    if not (np.isfinite(frame_time) and frame_time > 0):
        lines.fail(line, "expected 'Frame Time: <seconds per frame>' with a positive time")
    fps = _frame_rate(tokens[2])
    rows = lines.rows[lines.at:]
    if len(rows) != frames:
        raise InputError(f"{'truncated BVH file: ' if len(rows) < frames else ''}the header promises {frames} "
                         f"frames, {len(rows)} are there", lines.path)
    bad = next(((n, len(cells)) for n, cells in rows if len(cells) != n_channels), None)
    if bad:
        lines.fail(bad[0], f"a frame needs {n_channels} channel values (the hierarchy's), found {bad[1]}")
    try:
        values = np.array([c for _, cells in rows for c in cells], dtype=float).reshape(frames, n_channels)
    except ValueError:
        for n, cells in rows:
            for c in cells:
                try:
                    float(c)
                except ValueError:
                    lines.fail(n, f"a frame has a non-numeric value {c!r}")
    if not np.isfinite(values).all():
        raise InputError("a frame has a non-finite channel value (nan or inf)", lines.path)
    return values, fps


def _frame_rate(frame_time: str) -> float:
    """1 / ``frame_time``, rounded to the fewest decimals its written precision allows: ``0.033333`` is 30 fps, not
    30.0003, and ``0.016683`` is 59.94."""
    t = float(frame_time)
    decimals = len(frame_time.split(".")[1]) if "." in frame_time and "e" not in frame_time.lower() else 12
    fps = 1.0 / t
    slack = fps * fps * 0.5 * 10.0 ** -decimals               # the rate's uncertainty from the time's last digit
    return next((r for r in (round(fps, k) for k in range(7)) if abs(r - fps) <= slack), fps)


def _local_rotations(channels: tuple[str, ...], values: np.ndarray) -> np.ndarray | None:
    """``(F, 3, 3)`` rotation of a joint's rotation channels (intrinsic, in listed order), or None if it has none."""
    from scipy.spatial.transform import Rotation

    axes = "".join(c[0] for c in channels if c.endswith("rotation"))
    if not axes:
        return None
    cols = [i for i, c in enumerate(channels) if c.endswith("rotation")]
    return Rotation.from_euler(axes.upper(), values[:, cols], degrees=True).as_matrix()


def forward_kinematics(skeleton: BvhSkeleton, values: np.ndarray) -> np.ndarray:
    """World positions of every joint and end site.

    Args:
        skeleton: the hierarchy.
        values: ``(F, n_channels)`` channel values, file units and degrees.

    Returns:
        ``(F, J + E, 3)`` positions in file units and axes, in :attr:`BvhSkeleton.point_names` order.
    """
    f, j = values.shape[0], len(skeleton.names)
    pos, rot = np.zeros((f, j, 3)), np.zeros((f, j, 3, 3))
    start = 0
    for k, (parent, channels) in enumerate(zip(skeleton.parents, skeleton.channels)):
        v = values[:, start:start + len(channels)]
        start += len(channels)
        t = np.broadcast_to(skeleton.offsets[k], (f, 3)).copy()
        for i, c in enumerate(channels):
            if c.endswith("position"):
                t[:, "XYZ".index(c[0])] = v[:, i]
        local = _local_rotations(channels, v)
        local = np.broadcast_to(np.eye(3), (f, 3, 3)) if local is None else local
        if parent < 0:
            pos[:, k], rot[:, k] = t, local
        else:
            pos[:, k] = pos[:, parent] + np.einsum("fab,fb->fa", rot[:, parent], t)
            rot[:, k] = rot[:, parent] @ local
    ends = [pos[:, p] + rot[:, p] @ off for p, off in zip(skeleton.end_parents, skeleton.end_offsets)]
    return np.concatenate([pos, np.stack(ends, axis=1)], axis=1) if ends else pos


def _split_side(name: str) -> tuple[str | None, str]:
    """``("left"|"right"|None, base)`` of a joint name: ``LeftForeArm``, ``L_Knee``, ``thigh.L``, ``upper_arm.R``."""
    name = name.rsplit(":", 1)[-1]
    match = _SUFFIX.search(name)
    if match:
        return ("left" if match.group(1).lower().startswith("l") else "right"), name[:match.start()]
    match = _WORD.match(name) or _LETTER.match(name)
    if match:
        side = next(g for g in match.groups() if g).lower()
        return ("left" if side.startswith("l") else "right"), name[match.end():]
    return None, name


def _base(text: str) -> str:
    return re.sub(r"[^a-z0-9]", "", text.lower())


def skeleton_joint_map(skeleton: BvhSkeleton) -> dict[str, str]:
    """``{canonical or named joint: BVH point name}`` for the common namings (see the module table)."""
    found: dict[str, str] = {}
    sided = [(_split_side(n), n) for n in skeleton.names]
    has = {(side, _SIDED.get(_base(base))) for (side, base), _ in sided}
    for (side, base), raw in sided:
        key = _base(base)
        if side is None:
            target = _CENTRAL.get(key)
        elif key in _SIDED:
            joint = _SIDED[key]
            arm_follows = any(b in ("arm", "uparm", "upperarm") for (s, b0), _ in sided if s == side
                              for b in [_base(b0)])
            if key == "shoulder" and arm_follows:   # Mixamo, CMU, LAFAN1: LeftShoulder is the clavicle
                joint = "clavicle"
            target = f"{side}_{joint}"
        else:
            target = None
        if target and target not in found:
            found[target] = raw
    ends = zip(skeleton.point_names[len(skeleton.names):], skeleton.end_parents, skeleton.end_offsets)
    for end, parent, offset in ends:
        side, base = _split_side(skeleton.names[parent])
        length = float(np.linalg.norm(offset))
        if side and _SIDED.get(_base(base)) == "elbow" and (side, "wrist") not in has:
            found.setdefault(f"{side}_wrist", end)          # rigify: the forearm ends at the wrist
        elif side is None and _base(base) == "head" and length > 0:
            found.setdefault("head_top", end)
    return found


def read_bvh_points(path: str | os.PathLike) -> tuple[Motion3D, dict[str, str]]:
    """A BVH file's joints and end sites by forward kinematics, in the file's units and axes, named as written.

    Returns:
        The motion (``(F, J + E, 3)`` file units; joint names as written, end sites ``<joint>_end``) and
        :func:`skeleton_joint_map` of its skeleton.

    Raises:
        FileNotFoundError, InputError: see :func:`parse_bvh`.
    """
    skeleton, values, fps = parse_bvh(path)
    xyz = forward_kinematics(skeleton, values)
    try:
        motion = Motion3D(xyz, skeleton.point_names, fps, Path(path).stem)
    except ValueError as exc:
        raise InputError(str(exc), path) from None
    return motion, skeleton_joint_map(skeleton)

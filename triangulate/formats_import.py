"""Importing motion files for a teaching set: joints named, metres, z up, and a record of every guess.

:func:`import_motion` reads any motion file (:mod:`triangulate.formats`, plus BVH) and returns it the way a
teaching set stores motions:

1. joints: BVH skeletons through their naming (:mod:`triangulate.formats_bvh`), any file through a joint map
   (:mod:`triangulate.formats_mapping`: markers, means of markers, named extras); other joints are kept when
   their names spell a canonical joint, else dropped;
2. units: as the file states them (TRC ``Units``, C3D ``POINT:UNITS``), else given (``units``, the map's
   ``units``), else detected from the body's size, else an error asking for them;
3. up axis: given (``up``, the map's ``up``), else detected from the body (:mod:`triangulate.formats_axes`), else
   an error asking for it; then rotated to z up. mitori's own formats (NPZ, HDF5, CSV) are in the calibration's
   world frame already and are not rotated unless ``up`` is given.

The report says where each came from (``"file"``, ``"given"``, ``"detected"``) and why, for the console and the
motion's provenance.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

from base.errors import InputError
from triangulate.formats_axes import BODY_SPAN_M, body_span, check_axis, detect_units, detect_up, unit_scale, z_up
from triangulate.formats_mapping import JointMap, apply_joint_map
from triangulate.motion import Motion3D

log = logging.getLogger(__name__)

#: Formats whose axes are the file's own (mocap conventions differ); the others are mitori's world frame.
FOREIGN_AXES = (".trc", ".c3d", ".bvh")


def _read_raw(path: Path) -> tuple[Motion3D, str | None, dict[str, str]]:
    """The file's joints in its own axes; its stated units (None: not stated; metres already applied otherwise);
    the skeleton naming (BVH)."""
    suffix = path.suffix.lower()
    if suffix == ".bvh":
        from triangulate.formats_bvh import read_bvh_points

        motion, naming = read_bvh_points(path)
        return motion, None, naming
    if suffix == ".trc":
        from triangulate.formats import read_trc_units

        motion, stated = read_trc_units(path)
        return motion, stated, {}
    from triangulate.formats import read_motion

    return read_motion(path, y_up=False), "m", {}


def _units(motion: Motion3D, stated, given, path) -> tuple[Motion3D, dict]:
    if stated is not None:
        _check_size(motion, f"the file's units ({stated})", path)
        return motion, {"units": stated, "units_from": "file"}
    if given is not None:
        scale = unit_scale(given, "units")
        how = {"units": given, "units_from": "given"}
    else:
        unit, why = detect_units(motion.xyz, motion.joint_names)
        if unit is None:
            raise InputError(f"cannot tell the units: {why}; give them (--units m, cm, mm, in or metres per unit)",
                             path)
        scale, how = unit_scale(unit), {"units": unit, "units_from": "detected", "units_why": why}
    motion = Motion3D(motion.xyz * scale, motion.joint_names, motion.fps, motion.name)
    if how["units_from"] == "given":
        _check_size(motion, f"units {given!r}", path)
    return motion, how


def _check_size(motion: Motion3D, units: str, path) -> None:
    """Warn when, in metres, the body is not a person's size (units stated or given wrongly)."""
    span = body_span(motion.xyz, motion.joint_names)
    lo, hi = BODY_SPAN_M
    if span is not None and not lo <= span <= hi:
        log.warning("%s: with %s the body measures %.3g m from shoulders to ankles, not a person's %g-%g m: are the "
                    "units right?", path, units, span, lo, hi)


def _up(motion: Motion3D, given, foreign: bool, path) -> tuple[Motion3D, dict]:
    if given is None and not foreign:
        return motion, {"up": "z", "up_from": "world frame (not rotated)"}
    if given is not None:
        up, how = check_axis(given, "up"), {"up_from": "given"}
    else:
        up, why = detect_up(motion.xyz, motion.joint_names)
        if up is None:
            raise InputError(f"cannot tell the up axis: {why}; give it (--up x, y, z, -x, -y or -z)", path)
        how = {"up_from": "detected", "up_why": why}
    return Motion3D(z_up(motion.xyz, up), motion.joint_names, motion.fps, motion.name), {"up": up} | how


def import_motion(path: str | os.PathLike, *, joint_map: JointMap | None = None, up: str | None = None,
                  units: str | float | None = None, name: str | None = None) -> tuple[Motion3D, dict]:
    """Read a motion file as a teaching set stores it: named joints, metres, z up.

    Args:
        path: ``.bvh``, ``.trc``, ``.c3d``, ``.csv``, ``.h5``/``.hdf5`` or ``.npz``.
        joint_map: markers or joints onto joints (overrides a BVH skeleton's naming where they overlap); its
            ``up`` and ``units`` apply where the arguments are None.
        up: the file's up axis (None: the map's, else detected; mitori's own formats: not rotated).
        units: units where the file states none (None: the map's, else detected).
        name: the motion's name (default: the file's).

    Returns:
        The motion and a report: ``format``, ``units``/``units_from``, ``up``/``up_from`` (with ``*_why`` when
        detected), ``joints_from`` ({joint: [sources]}) and ``dropped`` (source joints not kept).

    Raises:
        FileNotFoundError: no such file.
        InputError: unreadable file, markers the map names but the file lacks, units or up axis that cannot be
            told (the message says which option to give), an invalid ``up`` or ``units``.
    """
    path = Path(path)
    raw, stated, naming = _read_raw(path)
    joint_map = joint_map or JointMap()
    up = up if up is not None else joint_map.up
    units = units if units is not None else joint_map.units
    motion, report = apply_joint_map(raw, joint_map.over(naming), f"{path.name}")
    if not motion.joint_names:
        raise InputError(f"no joint is canonical or mapped (it has {list(raw.joint_names)}); give a joint map", path)
    motion, how_units = _units(motion, stated, units, path)
    motion, how_up = _up(motion, up, path.suffix.lower() in FOREIGN_AXES, path)
    if name is not None:
        motion = Motion3D(motion.xyz, motion.joint_names, motion.fps, name)
    return motion, {"format": path.suffix.lower().lstrip(".")} | how_units | how_up | report

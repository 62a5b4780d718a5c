"""``mitori teach ...``: build, inspect and maintain teaching sets."""

from __future__ import annotations

import json
from pathlib import Path

from base.errors import ConfigError


def add_parser(sub) -> None:
    p = sub.add_parser("teach", help="build, inspect and maintain teaching sets (HDF5)",
                       description="Teaching sets hold the 3D motions that broadcast frames are matched against. "
                                   "Every change is atomic: an interrupted command leaves the old file intact.")
    ops = p.add_subparsers(dest="operation", metavar="OPERATION")
    ops.required = True
    _add_parsers(ops)


def _add_parsers(ops) -> None:
    q = ops.add_parser("create", help="create an empty teaching set")
    q.add_argument("teaching", type=Path)
    q.add_argument("--overwrite", action="store_true", help="replace an existing file")
    q.set_defaults(run=_create)

    q = ops.add_parser("add", help="add a motion file (BVH, TRC, C3D, CSV, HDF5, NPZ); creates the set if missing",
                       description="Add a motion. It keeps its own joints: the canonical ones (common spellings such "
                                   "as LShoulder, L_Knee or a BVH skeleton's LeftForeArm are recognised) and those a "
                                   "joint map names; it must have the joints the matched parts need. Units and up "
                                   "axis come from the file, the options, or the body itself (said on the console); "
                                   "when none can tell, the command asks for them. Formats: docs/mocap_import.md.")
    q.add_argument("teaching", type=Path)
    q.add_argument("motion", type=Path, help="motion file")
    q.add_argument("--name", help="motion name (default: from the file)")
    q.add_argument("--map", dest="mapping", action="append", default=[], metavar="SRC=JOINT",
                   help="joint-name mapping, e.g. --map LShoulder=left_shoulder (repeatable; common spellings "
                        "such as LShoulder or L_Shoulder are recognised without it)")
    q.add_argument("--joint-map", type=Path, metavar="TOML",
                   help="joint map file: markers onto joints, a joint centre as the mean of several markers "
                        "(e.g. configs/joint_map_pose2sim_trc.toml)")
    q.add_argument("--up", choices=("x", "y", "z", "-x", "-y", "-z"),
                   help="the file's up axis (default: the joint map's, else detected from the body)")
    q.add_argument("--units", help="units where the file states none (BVH; TRC without Units): m, cm, mm, in, ft "
                                   "or metres per unit (default: detected from the body's size)")
    q.add_argument("--match-parts", choices=("4", "8", "all"),
                   help="the parts matching will use; the motion must have their joints (default: [match] parts)")
    q.add_argument("--dedup-mm", type=float, default=0.0,
                   help="drop frames where every body part moved less than this (mm); default 0 keeps all")
    q.add_argument("--parts", type=int, choices=(4, 8), help="body parts compared by --dedup-mm (default: [teach] "
                                                             "dedup_parts)")
    q.add_argument("--meta", action="append", default=[], metavar="KEY=VALUE",
                   help="free-form metadata, e.g. --meta athlete=A.B. --meta date=2026-12-01 (repeatable)")
    q.add_argument("--raw-axes", action="store_true", help="the file is z up already (the same as --up z)")
    q.set_defaults(run=_add)

    q = ops.add_parser("info", help="list the motions: frames, joints, duration, quality")
    q.add_argument("teaching", type=Path)
    q.add_argument("--json", action="store_true", help="print JSON instead of a table")
    q.set_defaults(run=_info)

    q = ops.add_parser("remove", help="remove motions")
    q.add_argument("teaching", type=Path)
    q.add_argument("names", nargs="+")
    q.set_defaults(run=lambda a: _checked([], [a.teaching]) or _ops().remove(a.teaching, a.names)
                   or print(f"removed {', '.join(a.names)}"))

    q = ops.add_parser("rename", help="rename a motion")
    q.add_argument("teaching", type=Path)
    q.add_argument("old")
    q.add_argument("new")
    q.set_defaults(run=lambda a: _checked([], [a.teaching]) or _ops().rename(a.teaching, a.old, a.new)
                   or print(f"renamed {a.old} to {a.new}"))

    q = ops.add_parser("export", help="write a motion's kept frames to TRC, CSV, C3D, HDF5 or NPZ")
    q.add_argument("teaching", type=Path)
    q.add_argument("name")
    q.add_argument("-o", "--output", type=Path, required=True)
    q.add_argument("--raw-axes", action="store_true", help="TRC only: keep z up (default: OpenSim y up)")
    q.set_defaults(run=lambda a: _checked([a.teaching], [a.output]) or print(
        f"wrote {_ops().export(a.teaching, a.name, a.output, y_up=not a.raw_axes)}"))

    q = ops.add_parser("merge", help="copy the motions of several teaching sets into one")
    q.add_argument("inputs", type=Path, nargs="+")
    q.add_argument("-o", "--output", type=Path, required=True)
    q.set_defaults(run=lambda a: _checked(a.inputs, [a.output]) or print(
        f"merged {len(_ops().merge(a.inputs, a.output))} motions into {a.output}"))

    q = ops.add_parser("validate", help="check every motion of a teaching set: structure and content",
                       description="Check each motion: needed joints present and rarely missing, bone lengths "
                                   "consistent (mislabelled joints), left and right not swapped, a plausible frame "
                                   "rate for the motion's speed, jitter, and quality arrays that agree with the "
                                   "joints. Thresholds: the [teach.checks] table. Exit 1 when a check fails.")
    q.add_argument("teaching", type=Path)
    q.add_argument("--config", type=Path, help="run config TOML; its [teach.checks] table sets the thresholds")
    q.add_argument("--match-parts", choices=("4", "8", "all"),
                   help="the parts matching will use; their joints are needed (default: [match] parts)")
    q.set_defaults(run=_validate)

    q = ops.add_parser("migrate", help="rewrite a teaching set of an older schema version in the current one")
    q.add_argument("teaching", type=Path)
    q.set_defaults(run=_migrate)

    q = ops.add_parser("dedup", help="remove duplicate frames from stored motions")
    q.add_argument("teaching", type=Path)
    q.add_argument("--dedup-mm", type=float, required=True, help="displacement threshold (mm)")
    q.add_argument("--parts", type=int, choices=(4, 8), help="body parts compared (default: [teach] dedup_parts)")
    q.add_argument("--motion", dest="names", action="append", help="only this motion (repeatable)")
    q.set_defaults(run=_dedup)


def _ops():
    from teaching import ops

    return ops


def _checked(inputs, outputs) -> None:
    """Refuse outputs that are inputs, devices, folders or hard-linked files (:func:`base.outputs.check_outputs`);
    a set changed in place is its own output and only has to be a safe one."""
    from base.outputs import check_outputs

    check_outputs(inputs, outputs)


def _pairs(items: list[str], flag: str) -> dict[str, str]:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key or not value:
            raise ConfigError(f"{flag} {item!r}: expected KEY=VALUE")
        out[key] = value
    return out


def _create(args) -> int:
    _checked([], [args.teaching])
    print(f"created {_ops().create(args.teaching, overwrite=args.overwrite)}")
    return 0


def _dedup_config(args):
    """``--dedup-mm`` and ``--parts`` as a validated ``[teach]`` table; ConfigError (exit 2) naming the flag."""
    from teaching.config import TeachConfig

    if not args.dedup_mm >= 0:
        raise ConfigError(f"--dedup-mm must be >= 0, got {args.dedup_mm}")
    parts = {} if args.parts is None else {"dedup_parts": args.parts}
    return TeachConfig(dedup_threshold_mm=args.dedup_mm, **parts)


def _match_parts(args, config=None):
    """``--match-parts`` as the [match] parts value; default the run config's, else the schema's."""
    from match.config import MatchConfig

    if args.match_parts is None:
        return MatchConfig.default("parts") if config is None else config.match.parts
    return args.match_parts if args.match_parts == "all" else int(args.match_parts)


def _joint_map(args):
    from triangulate.formats_mapping import JointMap

    pairs = JointMap.from_pairs(_pairs(args.mapping, "--map"))
    if args.joint_map is None:
        return pairs
    loaded = JointMap.load(args.joint_map)                              # --map wins where both name a joint
    return JointMap(pairs.over(loaded).joints, loaded.up, loaded.units, loaded.origin)


def _add(args) -> int:
    _checked([args.motion, args.joint_map], [args.teaching])
    if args.raw_axes and args.up not in (None, "z"):
        raise ConfigError(f"--raw-axes says z up, --up says {args.up}: give one")
    row = _ops().add(args.teaching, args.motion, name=args.name, mapping=_joint_map(args), dedup=_dedup_config(args),
                     metadata=_pairs(args.meta, "--meta"), up="z" if args.raw_axes else args.up,
                     units=_units(args.units), match_parts=_match_parts(args))
    how = row["import"]
    for key in ("units", "up"):
        if how.get(f"{key}_from") == "detected":
            print(f"{row['motion']}: detected {key} {how[key]} ({how[f'{key}_why']}); give --{key} if that is wrong")
    if how.get("dropped"):
        print(f"{row['motion']}: dropped joints without a canonical name: {', '.join(how['dropped'])}")
    print(f"added {row['motion']}: kept {row['kept']} of {row['original']} frames, {len(row['joints'])} joints")
    return 0


def _units(text: str | None):
    """``--units`` as a unit name or a number of metres per unit."""
    if text is None:
        return None
    try:
        return float(text)
    except ValueError:
        return text


def _info(args) -> int:
    rows = _ops().info(args.teaching)
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    head = ("motion", "frames", "of", "joints", "fps", "duration_s", "missing_%")
    table = [head] + [(r["motion"], str(r["frames"]), str(r["original_frames"]), str(len(r["joints"])),
                       f"{r['fps']:g}", f"{r['duration_s']:.2f}", f"{r['missing_pct']:.1f}") for r in rows]
    widths = [max(len(row[i]) for row in table) for i in range(len(head))]
    for row in table:
        print("  ".join(cell.ljust(w) if i == 0 else cell.rjust(w) for i, (cell, w) in enumerate(zip(row, widths))))
    joint_sets: dict[tuple, list[str]] = {}
    for r in rows:
        joint_sets.setdefault(tuple(r["joints"]), []).append(r["motion"])
    for joints, motions in joint_sets.items():
        print(f"joints of {', '.join(motions)}: {' '.join(joints)}")
    version = f", schema version {rows[0]['schema_version']} (mitori teach migrate upgrades it)" if rows and rows[0][
        "schema_version"] != _current_schema() else ""
    print(f"{len(rows)} motions, {sum(r['frames'] for r in rows)} frames{version}")
    return 0


def _current_schema() -> int:
    from teaching.teaching_set import SCHEMA_VERSION

    return SCHEMA_VERSION


def _validate(args) -> int:
    from base.joints import parts_for
    from teaching.names import needed_joints

    config = None
    if args.config is not None:
        from mitori.config import load_config

        config = load_config(args.config)
    needs = needed_joints(parts_for(_match_parts(args, config)))
    problems = _ops().validate(args.teaching, needs, None if config is None else config.teach)
    for problem in problems:
        print(f"{args.teaching}: {problem}")
    if problems:
        print(f"{args.teaching}: {len(problems)} problem{'s' if len(problems) > 1 else ''}")
        return 1
    print(f"{args.teaching}: ok")
    return 0


def _migrate(args) -> int:
    _checked([], [args.teaching])
    old, new = _ops().migrate(args.teaching)
    print(f"{args.teaching}: schema version {old}" + (f" -> {new}" if old != new else " is current, unchanged"))
    return 0


def _dedup(args) -> int:
    _checked([], [args.teaching])
    for name, kept in _ops().dedup(args.teaching, _dedup_config(args), args.names).items():
        print(f"{name}: {kept} frames kept")
    return 0


"""``mitori calibrate refine|people``: a rig refined from the subject's 2D joints, or built from them alone."""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

from mitori.commands.common import checked_inputs

log = logging.getLogger(__name__)

_SOURCES_HELP = ("keypoint sources, one per camera, NAME=PATH (an OpenPose JSON folder, a COCO-style .json, a "
                 "DeepLabCut .csv/.h5, a plain .csv/.npz) or one tracks .npz holding every camera")


def add_subject_parsers(kinds) -> None:
    """Add ``refine`` and ``people`` to the ``mitori calibrate`` sub-commands ``kinds``."""
    refine = kinds.add_parser(
        "refine", help="refine a rig's camera poses from the subject's 2D joints",
        description="Bundle adjustment of the cameras' poses (optionally focal lengths) over the subject's own 2D "
                    "joints, the 3D joints free, robust loss, confidence weights; the calibration's world frame "
                    "and metric scale are kept. Prints each camera's change and the error before and after.")
    refine.add_argument("calibration", type=Path, metavar="CAL.toml",
                        help="Anipose/Pose2Sim calibration TOML, or a Qualisys .qca / .qca.txt")
    people = kinds.add_parser(
        "people", help="a rig from people alone: camera poses from the subject's 2D joints and known intrinsics",
        description="Relative poses from joint correspondences (essential matrices), chained over the camera "
                    "graph, refined by bundle adjustment; metric scale from the subject's height; a world frame "
                    "with the floor at z = 0 under the subject's feet and z up.")
    people.add_argument("--intrinsics", dest="calibration", type=Path, required=True, metavar="CAL.toml",
                        help="calibration TOML whose intrinsics are used (its poses are ignored)")
    people.add_argument("--subject-height", type=float, required=True, metavar="METRES",
                        help="the subject's stature, metres (sets the metric scale)")
    for p in (refine, people):
        p.add_argument("--keypoints", nargs="+", action="extend", required=True, metavar="[NAME=]PATH",
                       help=_SOURCES_HELP)
        p.add_argument("--layout", default=None, help="keypoint layout of OpenPose/COCO files: BODY_25, BODY_25B, "
                                                      "COCO_18, COCO_17, HALPE_26 (default: by keypoint count)")
        p.add_argument("--frames", default=None, metavar="A:B",
                       help="use frames A to B-1 only (either end may be left out; default: all)")
        p.add_argument("--solver", choices=("schur", "scipy", "pycolmap"), default=None,
                       help="bundle adjuster (default: SelfCalConfig.solver)")
        p.add_argument("--refine-focal", action="store_true", help="also refine each camera's focal length")
        p.add_argument("-o", "--output", type=Path, required=True, help="calibration TOML to write")
        p.add_argument("--report", type=Path, default=None, help="directory for report.json")
        p.set_defaults(run=run)


def frame_range(spec: str | None) -> slice:
    """``"A:B"`` -> ``slice(A, B)``; ConfigError (exit 2) on anything else."""
    from base.errors import ConfigError
    from triangulate.config import parse_frames

    try:
        return parse_frames(spec or "")
    except ValueError as exc:
        raise ConfigError(f"--{exc}") from None


def _read(args, cameras):
    from base.errors import InputError
    from capture.keypoints import read_tracks
    from triangulate.people import choose_people

    sources, layout = checked_inputs(args)
    tracks = read_tracks(sources, layout=layout, cameras=cameras, choose_people=choose_people)
    frames = frame_range(args.frames)
    xy, score = tracks.xy[:, frames], tracks.score[:, frames]
    if xy.shape[1] == 0:
        raise InputError(f"--frames {args.frames}: no frames left of the {tracks.n_frames} read")
    return tracks, xy, score


def _conf(args):
    from triangulate.selfcal import SelfCalConfig

    update = {"refine_focal": True} if args.refine_focal else {}
    if args.solver:
        update["solver"] = args.solver
    return SelfCalConfig().model_copy(update=update)


def _report(args, doc: dict) -> None:
    from base.files import write_text_atomic

    if args.report is not None:
        args.report.mkdir(parents=True, exist_ok=True)
        write_text_atomic(args.report / "report.json", json.dumps(doc, indent=2) + "\n")


def run(args: argparse.Namespace) -> int:
    from base.errors import ConfigError, InputError
    from capture.cameras.group import CameraGroup

    if not args.calibration.is_file():
        raise ConfigError("calibration file not found", args.calibration)
    cameras = CameraGroup.load(args.calibration)
    conf = _conf(args)
    tracks, xy, score = _read(args, cameras)
    if len(tracks.camera_names) < 2:
        raise InputError(f"keypoints of at least 2 cameras are needed, got {list(tracks.camera_names)}")
    missing = [n for n in cameras.names if n not in tracks.camera_names]
    if missing:
        log.warning("no keypoints for cameras %s: %s", missing,
                    "written unchanged" if args.kind == "refine" else "left out of the rig")
    group = cameras.subset(tracks.camera_names)
    if args.kind == "refine":
        return _run_refine(args, cameras, group, xy, score, conf)
    return _run_people(args, cameras, group, tracks, xy, score, conf)


def _run_refine(args, cameras, group, xy, score, conf) -> int:
    from triangulate.selfcal import refine_rig
    from triangulate.selfcal_run import merge_cameras, report_doc

    result = refine_rig(group, xy, score, conf)
    doc = report_doc(result, conf)
    if not result.ok:
        _report(args, doc)
        raise _failed(result.message)
    merge_cameras(cameras, result.cameras).save(args.output, {"refined_from": str(args.calibration),
                                                         "refine": result.message})
    _report(args, doc)
    print(result.table())
    print(result.message)
    print(f"wrote {args.output}" + (f" and {args.report}/report.json" if args.report else ""))
    return 0


def _run_people(args, cameras, group, tracks, xy, score, conf) -> int:
    from triangulate.people_rig import build_people_rig
    from triangulate.selfcal_run import merge_cameras, report_doc

    rig = build_people_rig(group, xy, score, tracks.joint_names, args.subject_height, refine=conf)
    if not rig.refinement.ok:
        raise _failed(rig.refinement.message)
    out = merge_cameras(cameras, rig.cameras) if len(group) == len(cameras) else rig.cameras
    out.save(args.output, {"built_from_people": True, "subject_height_m": args.subject_height})
    doc = report_doc(rig.refinement, conf) | {
        "edges": [{"parent": group.names[p], "child": group.names[c], "inliers": n} for p, c, n in rig.edges],
        "subject_height_m": args.subject_height}
    _report(args, doc)
    for p, c, n in rig.edges:
        print(f"{group.names[p]} -> {group.names[c]}: {n} inlier joints")
    print(rig.refinement.message)
    print(f"wrote {args.output}" + (f" and {args.report}/report.json" if args.report else ""))
    return 0


def _failed(message: str):
    from base.errors import InputError

    return InputError(message)

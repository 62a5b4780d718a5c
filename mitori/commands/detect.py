"""``mitori detect``: videos or image folders -> one 2D keypoint NPZ per input (and a contact sheet)."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from base.errors import ConfigError

_FLAGS = {"start": "--start", "stop": "--stop", "step": "--step", "fps": "--fps", "people": "--people",
          "backend": "--backend", "contact_sheet": "--contact-sheet", "threads": "--threads"}


def add_parser(sub) -> None:
    p = sub.add_parser(
        "detect", help="detect people's 2D joints in videos or image folders",
        description="Detect 2D joints in each video (or folder of images) with MediaPipe BlazePose (shipped; needs "
                    "pip install 'mitori[detect]') or your own backend. Writes DIR/<stem>.npz per input, the plain "
                    "keypoint format 'mitori triangulate --keypoints NAME=FILE' reads (xy, score, joint_names, "
                    "frames, plus fps and timestamps_s), in pixels of the original frames, and DIR/<stem>.png, a "
                    "contact sheet of sampled frames with the skeleton (left green, right red).")
    p.add_argument("inputs", nargs="+", type=Path, metavar="VIDEO_OR_FOLDER", help="video files or image folders")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="DIR", help="folder for the keypoint files")
    # Flags left out take the DetectConfig defaults (capture/detect/config.py, the one home of each default).
    p.add_argument("--start", type=int, default=None, help="first frame, a 0-based frame number (default: the first)")
    p.add_argument("--stop", type=int, default=None, help="stop before this frame (default: the end)")
    p.add_argument("--step", type=int, default=None, help="detect every STEP-th frame (default: every frame)")
    p.add_argument("--fps", type=float, default=None,
                   help="frame rate overriding the video's (default: the container's; 30 for image folders, warned)")
    p.add_argument("--people", type=int, default=None,
                   help="people kept per frame, each with a stable index (default: one)")
    p.add_argument("--contact-sheet", action=argparse.BooleanOptionalAction, default=None,
                   help="write DIR/<stem>.png for checking the detections by eye (default: yes)")
    p.add_argument("--backend", default=None,
                   help="blazepose (the default), or module:factory for your own detector (see docs/detection.md)")
    p.add_argument("--threads", type=int, default=None,
                   help="CPU threads per model in each process (default: one; inputs run in parallel processes)")
    p.add_argument("-j", "--jobs", type=int, default=None,
                   help="inputs detected in parallel processes (default: the CPU count)")
    p.set_defaults(run=run)


def settings(args: argparse.Namespace):
    """The command line as a :class:`~capture.detect.config.DetectConfig`; ConfigError naming the flag."""
    from pydantic import ValidationError

    from capture.detect.config import DetectConfig

    values = {key: getattr(args, key) for key in _FLAGS if getattr(args, key) is not None}
    try:
        conf = DetectConfig(**values)
    except ValidationError as exc:
        error = exc.errors()[0]
        key = str(error["loc"][0])
        raise ConfigError(f"{_FLAGS.get(key, key)}: {error['msg']} (got {error.get('input')!r})") from None
    if conf.stop is not None and conf.stop <= conf.start:
        raise ConfigError(f"--stop ({conf.stop}) must be after --start ({conf.start})")
    return conf


def run(args: argparse.Namespace) -> int:
    from base.outputs import check_outputs
    from capture.detect.batch import detect_all

    check_outputs(args.inputs, [], folders=[args.output])
    conf = settings(args)
    jobs = args.jobs if args.jobs is not None else (os.cpu_count() or 1)
    if jobs < 1:
        raise ConfigError(f"--jobs: expected at least 1, got {jobs}")
    for s in detect_all(args.inputs, args.output, conf, jobs):
        sheet = f", contact sheet {s['contact_sheet']}" if s["contact_sheet"] else ""
        fixed = s["sides_swapped"]
        print(f"{s['source']} -> {s['output']}: a person in {s['detected']}/{s['frames']} frames "
              f"({100 * s['detection_rate']:.1f}%), mean joint score {s['mean_score']:.2f}, left/right fixed in "
              f"{fixed} frame{'' if fixed == 1 else 's'}, {s['fps']:g} fps ({s['fps_source']}){sheet}")
    return 0

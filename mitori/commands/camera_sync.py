"""``mitori sync`` (this module is named apart from :mod:`triangulate.sync`): per-camera time offsets from the
subject's motion -> offsets.json."""

from __future__ import annotations

import argparse
import json
import logging
import math
from pathlib import Path

from mitori.commands.common import add_input_args, checked_inputs

log = logging.getLogger(__name__)


def add_parser(sub) -> None:
    p = sub.add_parser(
        "sync", help="find each camera's time offset from the subject's motion",
        description="Find each camera's time offset against a reference camera, to a fraction of a frame, from "
                    "the subject's 2D joints: coarse by correlating joint speeds, then by minimising the "
                    "multi-view reprojection error. Writes offsets.json (offset in frames and seconds, a "
                    "confidence, a warning where the offset is ambiguous); `mitori triangulate --offsets` "
                    "applies it. A camera's offset is positive when it started recording after the reference.")
    add_input_args(p, "keypoint sources, one per camera, as for mitori triangulate")
    p.add_argument("--fps", nargs="+", action="extend", default=None, metavar="FPS|NAME=FPS",
                   help="frame rate of every camera, or per camera (NAME=FPS ...; cameras at different rates are "
                        "aligned by time) (default: a tracks .npz's own; 30 for detector outputs, with a warning)")
    p.add_argument("--reference", default=None, help="camera whose clock the others follow (default: the first)")
    p.add_argument("--max-offset-frames", type=float, default=None,
                   help="largest offset searched either way, reference frames (default: SyncConfig.max_offset_frames)")
    p.add_argument("-o", "--output", type=Path, required=True, help="offsets JSON to write")
    p.set_defaults(run=run)


def frame_rates(values: list[str] | None):
    """``--fps`` values -> one rate, ``{camera: rate}``, or None; ConfigError on anything else."""
    from base.errors import ConfigError

    if values is None:
        return None
    try:
        if len(values) == 1 and "=" not in values[0]:
            rates = float(values[0])
            ok = rates > 0 and math.isfinite(rates)
        else:
            rates = {name: float(rate) for name, _, rate in (v.partition("=") for v in values)}
            ok = all(r > 0 and math.isfinite(r) for r in rates.values()) and all("=" in v for v in values)
    except ValueError:
        ok = False
    if not ok:
        raise ConfigError(f"--fps: expected one positive frame rate or NAME=FPS per camera, got {values}")
    return rates


def run(args: argparse.Namespace) -> int:
    from base.outputs import check_outputs
    from mitori.commands.common import source_paths
    from triangulate.config import SyncConfig
    from triangulate.sync_run import main

    sources, layout = checked_inputs(args)
    check_outputs([args.calibration, *source_paths(sources)], [args.output])
    fps = frame_rates(args.fps)
    if fps is None:
        if not (isinstance(sources, Path) and sources.suffix.lower() == ".npz"):
            log.warning("no --fps: detector outputs are read as 30 fps; offsets in seconds assume it")
        fps = 30.0
    update = {k: v for k, v in (("reference", args.reference), ("max_offset_frames", args.max_offset_frames))
              if v is not None}
    conf = SyncConfig().model_copy(update=update)
    output = main(conf, args.calibration, sources, args.output, layout=layout, fps=fps)
    print(_table(json.loads(output.read_text())))
    print(f"wrote {output}")
    return 0


def _table(doc: dict) -> str:
    rows = [("camera", "offset (frames)", "offset (s)", "confidence", "")]
    for cam in doc["cameras"]:
        ref = " (reference)" if cam["name"] == doc["reference"] else ""
        rows.append((cam["name"], f"{cam['offset_frames']:+.2f}", f"{cam['offset_s']:+.4f}",
                     f"{cam['confidence']:.2f}", ("AMBIGUOUS: " + cam["warning"]) if cam["ambiguous"] else ref))
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    return "\n".join("  ".join([r[0].ljust(widths[0])] + [r[i].rjust(widths[i]) for i in (1, 2, 3)] + [r[4]])
                     .rstrip() for r in rows)

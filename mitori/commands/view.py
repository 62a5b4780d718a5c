"""``mitori view``: the page's result view for a results file made by ``mitori match``."""

from __future__ import annotations

import argparse
from pathlib import Path

from mitori.commands.annotate import add_web_args, serve


def add_parser(sub) -> None:
    p = sub.add_parser("view", help="look at a match result in a web page",
                       description="Serve a local, read-only page with a results file of 'mitori match': per frame "
                                   "the clicks and the fitted joints, the score curve per motion, the chosen and "
                                   "runner-up teaching frames and the 3D pose (drag to rotate).")
    p.add_argument("result", type=Path, help="results file (.json) of mitori match")
    p.add_argument("--clip", type=Path, help="the clip (video, image folder or image) to draw under the joints")
    add_web_args(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from mitori.web.app import view_app
    from mitori.web.frames import open_clip

    app = view_app(args.result, None)
    notes = app.view_annotations or {}
    if args.clip:          # at the annotations' frame rate: images carry none
        app.clip = open_clip(args.clip, notes.get("fps"))
    size = notes.get("image_size")
    if app.clip is not None and size and list(app.clip.size_wh) != [int(v) for v in size]:
        from base.errors import InputError

        raise InputError(f"the clip is {app.clip.size_wh[0]}x{app.clip.size_wh[1]} but the annotations were made on "
                         f"{size[0]:g}x{size[1]:g}", args.clip)
    if app.clip is not None:
        app.clip.warm()
    print(f"mitori view: {args.result} ({len(app.result['frames'])} frames)")
    return serve(app, args)

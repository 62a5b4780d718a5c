"""``mitori annotate``: a local web page to click a broadcast clip's joints (and match them)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mitori.commands.common import add_config_args

_LOOPBACK = ("127.0.0.1", "localhost", "::1")


def add_web_args(p: argparse.ArgumentParser) -> None:
    """``--host``, ``--port`` and ``--no-browser``, shared with ``mitori view``."""
    p.add_argument("--host", default="127.0.0.1",
                   help="address to serve on (default 127.0.0.1, this machine only; another address prints a "
                        "warning: anyone who can reach it and has the URL can read the clip and edit the file)")
    p.add_argument("--port", type=int, default=0, help="port (default: a free one)")
    p.add_argument("--no-browser", action="store_true", help="print the URL only; do not open a browser")


def add_parser(sub) -> None:
    p = sub.add_parser("annotate", help="click a broadcast clip's joints in a web page (and match them)",
                       description="Serve a local page that shows the clip's frames, guides the clicks through the "
                                   "12 limb joints and saves the annotation JSON of 'mitori match' on every change. "
                                   "With --teaching, a button matches the annotated frames and shows the answer.")
    p.add_argument("clip", type=Path, help="a video, a folder of images (one per frame) or one image")
    p.add_argument("-o", "--output", type=Path,
                   help="annotation file (.json); resumed when it exists (default: CLIP.annotations.json beside "
                        "the clip)")
    p.add_argument("--teaching", type=Path, help="teaching set (.h5) for the page's match button")
    p.add_argument("--fps", type=float, help="the clip's frame rate (default: the video's; 30, with a warning, for "
                                              "images)")
    p.add_argument("--detect", action="store_true",
                   help="propose joints with the 2D pose detector, BlazePose (needs pip install 'mitori[detect]')")
    add_web_args(p)
    add_config_args(p, "match", "match.smoothing=viterbi")
    p.set_defaults(run=run)


def default_output(clip: Path) -> Path:
    """``clip.mp4`` -> ``clip.annotations.json`` beside it; a folder ``frames/`` -> ``frames.annotations.json``."""
    clip = clip.resolve()
    stem = clip.name if clip.is_dir() else clip.stem
    return clip.parent / f"{stem}.annotations.json"


def run(args: argparse.Namespace) -> int:
    from base.errors import ConfigError
    from mitori.config import load_config
    from mitori.web.app import WebApp, load_library
    from mitori.web.frames import open_clip
    from mitori.web.store import AnnotationStore

    conf = load_config(args.config, list(args.overrides)).match
    if args.fps is not None and not args.fps > 0:
        raise ConfigError(f"--fps must be positive, got {args.fps}")
    proposer = None
    if args.detect:                 # made before the page opens: a missing runtime or model fails here
        from mitori.web.proposals import Proposer

        proposer = Proposer()
    from base.outputs import check_outputs

    output = args.output or default_output(args.clip)
    check_outputs([args.clip, args.teaching, args.config], [output])   # the annotation file is edited in place
    clip = open_clip(args.clip, args.fps)
    store = AnnotationStore(output, clip.size_wh, clip.frame_count, clip.fps,
                            clip.image_path if clip.kind != "video" else None)
    library = load_library(args.teaching) if args.teaching else None
    app = WebApp("annotate", clip=clip, store=store, teaching=args.teaching, match_config=conf, library=library,
                 proposer=proposer)
    clip.warm()
    state = "resuming" if store.resumed else "will create"
    print(f"mitori annotate: {clip.path} ({clip.frame_count} frames, {clip.size_wh[0]}x{clip.size_wh[1]}, "
          f"{clip.fps:g} fps{' assumed' if clip.fps_source == 'default' else ''}); {state} {output}")
    return serve(app, args)


def serve(app, args: argparse.Namespace) -> int:
    """Serve ``app`` until Ctrl+C; prints the URL (and opens a browser unless ``--no-browser``)."""
    from mitori.web.server import AppServer

    if args.host not in _LOOPBACK:
        print(f"mitori: warning: serving on {args.host}, not only this machine: anyone who can reach it and has "
              "the URL can see the clip and change the annotation file", file=sys.stderr)
    server = AppServer(app, args.host, args.port)
    print(f"open {server.url}  (Ctrl+C stops)", flush=True)
    if not args.no_browser:
        import webbrowser

        webbrowser.open(server.url)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        print("mitori: stopped", file=sys.stderr)
    finally:
        server.server_close()
        if app.clip is not None:
            app.clip.close()
    return 0

"""Pictures of a match (PNG, matplotlib's Agg backend, imported only here): the score curves, one panel per motion
(paper Fig. 4); the clicks with the fitted pose over the image, left and right in their own colours and the
swapped / mirrored readings written on it (Fig. 6); and the recovered 3D pose seen from the fitted camera and
from the side (Fig. 7)."""

from __future__ import annotations

import collections
import hashlib
import logging
import re
from pathlib import Path

import numpy as np

from base.figure_layout import fixed_margins
from base.joints import COCO_BONES, PARTS_8
from match.annotations import Annotations
from match.result import MatchResult
from teaching.library import Library

log = logging.getLogger(__name__)

LEFT, RIGHT, MIDDLE = "#1f77b4", "#d62728", "0.35"
#: At most this many motion panels: the motions with the lowest scores (the chosen one always among them).
MAX_PANELS = 6


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


#: A clip id longer than this is cut in file names (the rest is in the hash).
MAX_CLIP_CHARS = 80


def safe_clip_name(clip: str) -> str:
    """``clip`` as a file-name part: itself when it is already safe (letters, digits, ``_.-``, not starting with
    ``.``, at most :data:`MAX_CLIP_CHARS`; ``clip`` when empty), else sanitised plus ``-`` and 8 hex digits of
    the exact id's SHA-256, so that ids sanitising alike (``a b`` and ``a_b``, ``a/b`` and ``a:b``) never share
    a file."""
    if not clip:
        return "clip"                                   # no clip id (one picture set per frame number)
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", clip)[:MAX_CLIP_CHARS].lstrip(".")
    if safe == clip:
        return safe
    return f"{safe or 'clip'}-{hashlib.sha256(clip.encode('utf-8', 'surrogatepass')).hexdigest()[:8]}"


def _stem(result: MatchResult) -> str:
    return f"{safe_clip_name(result.clip)}_frame{result.query_frame:06d}"


def _side(name: str) -> str:
    return LEFT if name.startswith("left_") else RIGHT if name.startswith("right_") else MIDDLE


def unscored_note(result: MatchResult) -> str:
    """``"rows without a score: 180 not proposed by the shortlist, 2 missing joint in teaching frame"``, or ""."""
    counts = collections.Counter(r for r, s in zip(result.frame_reasons, result.scores) if not np.isfinite(s) and r)
    if not counts:
        return ""
    return "rows without a score (gaps): " + ", ".join(f"{n} {r}" for r, n in counts.most_common())


def _panel_motions(result: MatchResult, library: Library) -> list[int]:
    best = [np.nanmin(np.where(np.isfinite(result.scores[library.motion_index == m]),
                               result.scores[library.motion_index == m], np.nan), initial=np.inf)
            for m in range(len(library.motion_names))]
    order = [int(m) for m in np.argsort(best, kind="stable")]
    chosen = [int(library.motion_index[result.library_index])] if result.ok else []
    return (chosen + [m for m in order if m not in chosen])[:MAX_PANELS]


def plot_scores(result: MatchResult, library: Library, path: Path) -> Path:
    """Fig. 4: the score (``e_n`` or ``rss``, px) and, with 3-tap smoothing, its mean (the paper's ``e_w``) over
    each motion's teaching frames, one named panel per motion, the choice marked, unscored rows explained."""
    plt = _pyplot()
    motions = _panel_motions(result, library)
    fig, axes = plt.subplots(len(motions), 1, figsize=(9, 1.2 + 1.6 * len(motions)), squeeze=False, sharey=True)
    for ax, m in zip(axes[:, 0], motions):
        rows = np.flatnonzero(library.motion_index == m)
        x = library.frame_index[rows]
        ax.plot(x, np.where(np.isfinite(result.scores[rows]), result.scores[rows], np.nan), "-", color="0.55",
                lw=1, label="score")
        if result.smoothing == "3tap":
            ax.plot(x, np.where(np.isfinite(result.smoothed_scores[rows]), result.smoothed_scores[rows], np.nan),
                    "-", color=LEFT, lw=1.6, label="3-tap mean (minimised)")
        unscored = ~np.isfinite(result.scores[rows])
        for xi in x[unscored]:
            ax.axvspan(xi - 0.5, xi + 0.5, color="0.93", lw=0, zorder=0)
        if result.ok and library.motion_index[result.library_index] == m:
            ax.axvline(result.teaching_frame, color=RIGHT, lw=1,
                       label=f"chosen: frame {result.teaching_frame} ({result.score:.1f} px)")
        ax.set_ylabel("px")
        ax.set_title(f"{library.motion_names[m]} ({len(rows)} rows, {unscored.sum()} unscored)", fontsize=9,
                     loc="left")
        ax.legend(loc="upper right", fontsize=7)
    axes[-1, 0].set_xlabel("teaching frame (original numbering)")
    others = len(library.motion_names) - len(motions)
    note = unscored_note(result) + (f"; {others} other motions not shown" if others > 0 else "")
    how = {"viterbi": "chosen by the clip's best path", "3tap": "chosen: the 3-tap mean's minimum",
           "none": "chosen: the score's minimum"}.get(result.smoothing, result.smoothing)
    fig.suptitle(f"{_stem(result)}: score per teaching frame, lower is better; {how}", fontsize=10)
    if note:
        fig.text(0.01, 0.005, note, fontsize=7, color="0.3", va="bottom")
    fixed_margins(fig, left=0.65, right=0.15, bottom=0.75 if note else 0.55, top=0.55, hspace=0.55)
    return _save(fig, path)


def _background(ax, image: str | None, base: Path, image_wh, view=None) -> None:
    """The frame under the drawing; with ``view`` (x0, x1, y0, y1 in pixels) only the pixels it shows are drawn
    (a zoomed 1080p frame drew all of it: ~0.1 s per picture)."""
    w, h = image_wh
    if image:
        path = (base / image) if not Path(image).is_absolute() else Path(image)
        try:
            import matplotlib.image as mpimg

            pixels = mpimg.imread(path)
            c0, r0 = 0, 0
            if view is not None:
                c0, r0 = max(int(np.floor(view[0])), 0), max(int(np.floor(view[2])), 0)
                c1, r1 = int(np.ceil(view[1])) + 1, int(np.ceil(view[3])) + 1
                pixels = pixels[r0:r1, c0:c1]
            ax.imshow(pixels, extent=(c0 - 0.5, c0 + pixels.shape[1] - 0.5, r0 + pixels.shape[0] - 0.5, r0 - 0.5))
        except (OSError, ValueError, SyntaxError) as exc:
            log.warning("could not read image %s (%s); drawing on a blank canvas", path, exc)
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    ax.set_aspect("equal")


def _zoom_box(xy: np.ndarray, image_wh) -> tuple[float, float, float, float]:
    """The clicked person large: their bounding box with half its size around it, within the image; (x0, x1, y0,
    y1) in pixels."""
    finite = xy[np.isfinite(xy).all(1)]
    w, h = image_wh
    if not len(finite):
        return -0.5, w - 0.5, -0.5, h - 0.5
    lo, hi = finite.min(0), finite.max(0)
    c, half = (lo + hi) / 2, max((hi - lo).max() * 0.75, 40.0)
    return max(c[0] - half, -0.5), min(c[0] + half, w - 0.5), max(c[1] - half, -0.5), min(c[1] + half, h - 0.5)


def _zoom(ax, box) -> None:
    ax.set_xlim(box[0], box[1])
    ax.set_ylim(box[3], box[2])


def flags_text(result: MatchResult) -> str:
    """The readings that won, as written on the clicks picture."""
    if not result.ok:
        return f"no fit: {result.reason}"
    mirror = "" if not np.isfinite(result.mirror_ambiguity) else f" (other flip x{result.mirror_ambiguity:.2f})"
    return (f"labels {'SWAPPED left/right' if result.swapped else 'as clicked'} · depth "
            f"{'MIRRORED start won' if result.mirrored else 'plain start won'}{mirror} · "
            f"ambiguity x{result.ambiguity:.2f} · {result.motion} frame {result.teaching_frame}")


def plot_clicks(result: MatchResult, clicks, image: str | None, base: Path, path: Path) -> Path:
    """Fig. 6: clicked joints (circles, thick lines) and the fitted pose reprojected (crosses, thin lines), the
    person's left in blue and right in red, the winning readings written on top."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 7.4))
    box = _zoom_box(clicks.xy, clicks.image_wh)
    _background(ax, image, base, clicks.image_wh, box)
    clicked = dict(zip(clicks.joint_names, clicks.xy))
    fitted = dict(zip(result.joint_names, result.joints2d)) if result.ok else {}
    if result.swapped:                  # the fit read the clicks with left and right exchanged: show it that way
        from base.joints import mirror_name

        clicked = {mirror_name(n): xy for n, xy in clicked.items()}
    for p in PARTS_8:
        colour = _side(p.proximal)
        if p.proximal in clicked and p.distal in clicked:
            ax.plot(*np.array([clicked[p.proximal], clicked[p.distal]]).T, "-", color=colour, lw=3, alpha=0.6)
        if p.proximal in fitted and p.distal in fitted:
            ax.plot(*np.array([fitted[p.proximal], fitted[p.distal]]).T, "--", color=colour, lw=1.2)
    for name, xy in clicked.items():
        ax.plot(*xy, "o", color=_side(name), ms=6, mfc="none", mew=1.5)
    for name, xy in fitted.items():
        if name in clicked and np.isfinite(xy).all():
            ax.plot(*xy, "x", color=_side(name), ms=5)
    _zoom(ax, box)
    ax.set_title(f"{_stem(result)}: clicks (o, thick) and fitted pose (x, dashed); left blue, right red",
                 fontsize=9)
    ax.text(0.01, 0.99, flags_text(result), transform=ax.transAxes, va="top", fontsize=8,
            bbox={"facecolor": "white", "alpha": 0.85, "edgecolor": "0.6"})
    fixed_margins(fig, left=0.6, right=0.15, bottom=0.45, top=0.35)
    return _save(fig, path)


def plot_pose(result: MatchResult, path: Path) -> Path:
    """Fig. 7: the chosen teaching pose in camera axes, seen from the fitted camera (x right, y down) and from
    the side (depth z right, y down), the person's left in blue and right in red."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(8, 4.6))
    cam = dict(zip(result.joint_names, result.joints_cam)) if result.ok else {}
    views = (("from the fitted camera", 0, "x (m)"), ("from the side", 2, "depth z (m)"))
    for ax, (title, col, label) in zip(axes, views):
        for a, b in COCO_BONES:
            if a in cam and b in cam and np.isfinite(cam[a]).all() and np.isfinite(cam[b]).all():
                colour = _side(a) if _side(a) == _side(b) else MIDDLE
                ax.plot([cam[a][col], cam[b][col]], [cam[a][1], cam[b][1]], "-", color=colour, lw=2)
        pts = np.array([v for v in cam.values() if np.isfinite(v).all()]).reshape(-1, 3)
        if len(pts):
            c, half = (pts.min(0) + pts.max(0)) / 2, max(np.ptp(pts, axis=0).max() / 2 + 0.1, 0.3)
            ax.set(xlim=(c[col] - half, c[col] + half), ylim=(c[1] + half, c[1] - half))
        ax.set_aspect("equal")
        ax.set(title=title, xlabel=label, ylabel="y (m, down)")
    what = f"{result.motion}, teaching frame {result.teaching_frame}" if result.ok else "no fit"
    fig.suptitle(f"{_stem(result)}: the chosen pose ({what}); left blue, right red", fontsize=10)
    fixed_margins(fig, left=0.75, right=0.15, bottom=0.55, top=0.6, wspace=0.85)
    return _save(fig, path)


def _save(fig, path: Path) -> Path:
    from base.files import atomic_path

    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        with atomic_path(path) as tmp:                  # the temporary file goes on every exit path
            # zlib level 1: a third of level 6's time for these flat-coloured pictures, ~10 % larger
            fig.savefig(tmp, format="png", dpi=100, pil_kwargs={"compress_level": 1})
    finally:
        _pyplot().close(fig)
    return path


def _remove_stale_temporaries(out: Path) -> None:
    """Remove the temporary PNGs (``.<name>.png.<random>.tmp``, :class:`base.files.AtomicFile`'s) that a run
    killed by SIGKILL left in ``out`` (every other exit path removes its own), saying so."""
    stale = sorted(p for p in out.glob(".*.png.*.tmp") if p.is_file() and not p.is_symlink())
    for p in stale:
        p.unlink(missing_ok=True)
    if stale:
        log.warning("%s: removed %d temporary file(s) left by an interrupted run", out, len(stale))


def save_figures(results: list[MatchResult], library: Library, annotations: Annotations, out: Path,
                 base: Path = Path(".")) -> list[Path]:
    """The three pictures of every result into ``out`` (``<clip>_frame<NNNNNN>_{scores,clicks,pose}.png``, the
    clip id made safe by :func:`safe_clip_name`; a second frame of one name gets ``_2``, ``_3`` ...). ``out`` is
    created even for no frames (a run's stamp records it).

    ``base`` resolves relative image paths of the annotation file.
    """
    out.mkdir(parents=True, exist_ok=True)
    _remove_stale_temporaries(out)
    written, used = [], collections.Counter()
    for result, frame in zip(results, annotations.frames):
        stem = _stem(result)
        used[stem.casefold()] += 1                      # casefold: one file on a case-insensitive file system
        if used[stem.casefold()] > 1:
            stem = f"{stem}_{used[stem.casefold()]}"
        written.append(plot_scores(result, library, out / f"{stem}_scores.png"))
        written.append(plot_clicks(result, frame.clicks, frame.image, base, out / f"{stem}_clicks.png"))
        written.append(plot_pose(result, out / f"{stem}_pose.png"))
    return written

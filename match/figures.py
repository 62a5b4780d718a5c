"""Pictures of a match (PNG, matplotlib's Agg backend, imported only here): the score curve over the teaching
frames (paper Fig. 4), the clicks with the fitted body axes over the image (Fig. 6), and the recovered 3D pose
(Fig. 7)."""

from __future__ import annotations

import logging
import re
from pathlib import Path

import numpy as np

from base.joints import COCO_BONES, PARTS_8
from match.annotations import Annotations
from match.result import MatchResult
from teaching.library import Library

log = logging.getLogger(__name__)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _stem(result: MatchResult) -> str:
    clip = re.sub(r"[^A-Za-z0-9_.-]+", "_", result.clip) or "clip"
    return f"{clip}_frame{result.query_frame:06d}"


def plot_scores(result: MatchResult, library: Library, path: Path) -> Path:
    """Fig. 4: the score (``e_n`` or ``rss``, px) and its 3-tap mean (the paper's ``e_w``) over the library rows,
    one colour band
    per motion, the choice marked."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9, 3.5))
    rows = np.arange(len(library))
    curves = [("score", result.scores, "-")] + ([("3-tap mean", result.smoothed_scores, "--")]
                                                 if result.smoothing == "3tap" else [])
    for name, curve, style in curves:
        ax.plot(rows, np.where(np.isfinite(curve), curve, np.nan), style, lw=1, label=name)
    for m in range(len(library.motion_names)):
        inside = np.flatnonzero(library.motion_index == m)
        if inside.size and m % 2:
            ax.axvspan(inside[0] - 0.5, inside[-1] + 0.5, color="0.92", zorder=0)
    if result.ok:
        ax.axvline(result.library_index, color="r", lw=1, label=f"{result.motion} frame {result.teaching_frame}")
    ax.set(xlabel="teaching frame (library row)", ylabel="score (px)", title=f"{_stem(result)}: score curve")
    ax.legend(loc="upper right", fontsize=8)
    return _save(fig, path)


def _background(ax, image: str | None, base: Path, image_wh) -> None:
    w, h = image_wh
    if image:
        path = (base / image) if not Path(image).is_absolute() else Path(image)
        try:
            import matplotlib.image as mpimg

            ax.imshow(mpimg.imread(path), extent=(-0.5, w - 0.5, h - 0.5, -0.5))
        except (OSError, ValueError, SyntaxError) as exc:
            log.warning("could not read image %s (%s); drawing on a blank canvas", path, exc)
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    ax.set_aspect("equal")


def plot_clicks(result: MatchResult, clicks, image: str | None, base: Path, path: Path) -> Path:
    """Fig. 6: clicked joints and centrelines (green) with the fitted pose's body axes reprojected (red)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 8 * clicks.image_wh[1] / clicks.image_wh[0]))
    _background(ax, image, base, clicks.image_wh)
    clicked = dict(zip(clicks.joint_names, clicks.xy))
    fitted = dict(zip(result.joint_names, result.joints2d))
    for p in PARTS_8:
        if p.proximal in clicked and p.distal in clicked:
            ax.plot(*np.array([clicked[p.proximal], clicked[p.distal]]).T, "g-", lw=2)
        if result.ok and p.proximal in fitted and p.distal in fitted:
            ax.plot(*np.array([fitted[p.proximal], fitted[p.distal]]).T, "r-", lw=1.5)
    ax.plot(*clicks.xy.T, "go", ms=4, label="clicks")
    ax.set_title(f"{_stem(result)}: clicks (green), fitted body axes (red)")
    return _save(fig, path)


def plot_pose(result: MatchResult, path: Path) -> Path:
    """Fig. 7: the recovered 3D pose (teaching coordinates, metres)."""
    plt = _pyplot()
    fig = plt.figure(figsize=(5, 5))
    ax = fig.add_subplot(projection="3d")
    xyz = dict(zip(result.joint_names, result.joints3d))
    for a, b in COCO_BONES:
        if a in xyz and b in xyz:
            ax.plot(*np.array([xyz[a], xyz[b]]).T, "b-")
    pts = result.joints3d[np.isfinite(result.joints3d).all(1)]
    if len(pts):
        centre, half = pts.mean(0), max(np.ptp(pts, axis=0).max() / 2, 0.1)
        ax.set(xlim=(centre[0] - half, centre[0] + half), ylim=(centre[1] - half, centre[1] + half),
               zlim=(centre[2] - half, centre[2] + half))
    ax.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)",
           title=f"{result.motion} frame {result.teaching_frame}" if result.ok else "no fit")
    return _save(fig, path)


def _save(fig, path: Path) -> Path:
    from base.files import atomic_path

    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=100)
    _pyplot().close(fig)
    return path


def save_figures(results: list[MatchResult], library: Library, annotations: Annotations, out: Path,
                 base: Path = Path(".")) -> list[Path]:
    """The three pictures of every result into ``out`` (``<clip>_frame<NNNNNN>_{scores,clicks,pose}.png``).

    ``base`` resolves relative image paths of the annotation file.
    """
    written = []
    for result, frame in zip(results, annotations.frames):
        stem = _stem(result)
        written.append(plot_scores(result, library, out / f"{stem}_scores.png"))
        written.append(plot_clicks(result, frame.clicks, frame.image, base, out / f"{stem}_clicks.png"))
        written.append(plot_pose(result, out / f"{stem}_pose.png"))
    return written

"""Calibration reports: a JSON of the numbers and PNG pictures (corner coverage per camera, the 3D rig).

``report.json`` holds, per camera, the reprojection RMS (px), the views and corners used and the image
coverage (share of a 10 x 10 grid holding a corner), plus the rig totals and warnings. Pictures are drawn
with matplotlib's Agg backend, imported here only. Every file is written atomically.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from base.figure_layout import fixed_margins
from base.files import atomic_path, write_text_atomic
from capture.calibration.intrinsics import IntrinsicsResult
from capture.calibration.rig import RigResult

_PNG_META = {"Software": None}  # no version string in the files: same inputs, same bytes


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def rig_report(result: RigResult) -> dict:
    """The numbers of a rig calibration, as a JSON-ready dict."""
    return {
        "rms_px": round(result.rms_px, 6),
        "cameras": [{"name": r.name, "rms_px": round(r.rms_px, 6), "views_used": r.views_used,
                     "corners_used": r.corners_used, "coverage": round(r.coverage, 4)} for r in result.per_camera],
        "views_used": int(np.isfinite(result.world_from_board[:, 0, 0]).sum()),
        "views_total": int(len(result.world_from_board)),
        "corners_used": int(len(result.observations)),
        "outlier_corners": int(result.outliers),
        "intrinsics": {name: intrinsics_report(r) for name, r in result.intrinsics.items()},
        "warnings": list(result.warnings),
    }


def intrinsics_report(result: IntrinsicsResult) -> dict:
    """The numbers of one camera's intrinsics calibration, as a JSON-ready dict."""
    used = np.flatnonzero(result.used)
    return {
        "ok": bool(result), "reason": result.reason, "fisheye": result.fisheye,
        "K": np.round(result.K, 6).tolist() if result else None,
        "dist": np.round(result.dist, 8).tolist() if result else None,
        "rms_px": round(result.rms_px, 6) if result else None,
        "std": {k: round(v, 6) for k, v in result.std.items()} if result else None,
        "views_used": int(len(used)), "views_total": int(len(result.used)),
        "corners_used": int(sum(len(result.detections[v]) for v in used)),
        "coverage": round(result.coverage, 4),
        "view_rms_px": {result.labels[v]: round(float(result.view_rms_px[v]), 6) for v in used},
        "rejected": {result.labels[v]: why for v, why in sorted(result.rejected.items())},
        "warnings": list(result.warnings),
    }


def _save(fig, path: Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=100, metadata=_PNG_META, pil_kwargs={"compress_level": 1})
    return path


def plot_coverage(xy: np.ndarray, image_wh, title: str, path: str | os.PathLike) -> Path:
    """A picture of where in the image the corners ``xy (N, 2)`` were (pixels), written to ``path``."""
    plt = _pyplot()
    w, h = image_wh
    fig, ax = plt.subplots(figsize=(6.4, 6.4 * h / w + 0.6))
    ax.scatter(xy[:, 0], xy[:, 1], s=2, alpha=0.5)
    ax.set(xlim=(0, w), ylim=(h, 0), aspect="equal", title=title, xlabel="x (px)", ylabel="y (px)")
    fixed_margins(fig, left=0.75, right=0.2, bottom=0.5, top=0.35)
    out = _save(fig, Path(path))
    plt.close(fig)
    return out


def plot_rig(result: RigResult, path: str | os.PathLike, axis_m: float = 0.3) -> Path:
    """A 3D plot of the cameras (centre and optical axis) and the board positions, metres."""
    plt = _pyplot()
    cams = result.cameras
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    for c, name in enumerate(cams.names):
        centre, axis = cams.centers[c], cams.R[c, 2]
        ax.plot(*np.stack([centre, centre + axis_m * axis]).T, color="C0")
        ax.text(*centre, name, fontsize=8)
    ax.scatter(*cams.centers.T, color="C0", s=20)
    boards = result.world_from_board[np.isfinite(result.world_from_board[:, 0, 0])]
    ax.scatter(*boards[:, :, 3].T, color="C1", s=4, alpha=0.6, label="board origins")
    ax.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)", title=f"rig: RMS {result.rms_px:.3f} px")
    ax.legend(loc="upper left")
    fig.subplots_adjust(left=0.02, right=0.98, bottom=0.02, top=0.95)
    out = _save(fig, Path(path))
    plt.close(fig)
    return out


def write_rig_report(result: RigResult, out_dir: str | os.PathLike) -> dict[str, Path]:
    """Write ``report.json``, ``coverage_<camera>.png`` per camera and ``rig.png`` into ``out_dir``."""
    out_dir = Path(out_dir)
    paths = {"report": out_dir / "report.json"}
    write_text_atomic(paths["report"], json.dumps(rig_report(result), indent=2) + "\n")
    obs = result.observations
    for c, name in enumerate(result.cameras.names):
        r = result.per_camera[c]
        paths[f"coverage_{name}"] = plot_coverage(
            obs.xy[obs.camera == c], result.cameras.image_wh[c],
            f"{name}: {r.corners_used} corners in {r.views_used} views, RMS {r.rms_px:.3f} px",
            out_dir / f"coverage_{name}.png")
    paths["rig"] = plot_rig(result, out_dir / "rig.png")
    return paths


def write_intrinsics_report(result: IntrinsicsResult, name: str, out_dir: str | os.PathLike) -> dict[str, Path]:
    """Write ``report.json`` and ``coverage_<name>.png`` for one camera's intrinsics into ``out_dir``."""
    out_dir = Path(out_dir)
    paths = {"report": out_dir / "report.json"}
    write_text_atomic(paths["report"], json.dumps({name: intrinsics_report(result)}, indent=2) + "\n")
    used = np.flatnonzero(result.used)
    xy = np.concatenate([result.detections[v].xy for v in used]) if len(used) else np.zeros((0, 2))
    paths[f"coverage_{name}"] = plot_coverage(xy, result.image_wh, f"{name}: {len(xy)} corners in {len(used)} views",
                                              out_dir / f"coverage_{name}.png")
    return paths

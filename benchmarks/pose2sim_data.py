"""The Pose2Sim demo recordings (BSD-3-Clause, (c) perfanalytics), fetched from PyPI and cached.

``pip download --no-deps pose2sim==X`` into ``$MITORI_CACHE`` (default ``~/.cache/mitori/realdata``), then the
wheel is unzipped beside it (``pose2sim-X-py3-none-any/``). Nothing is downloaded when that folder exists.
Shared by the real-data benchmarks; never used by the test suite.
"""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np

SINGLE = "0.10.49"   # videos, checkerboard images, the Qualisys file (cameras cam01..cam04)
OPENPOSE = "0.4.15"  # OpenPose BODY_25B JSON, Pose2Sim's TOML and TRC
CAMERAS = ("cam01", "cam02", "cam03", "cam04")
BENCH_CACHE = Path(os.environ.get("MITORI_BENCH_CACHE", Path.home() / ".cache" / "mitori" / "bench"))


def cache_dir() -> Path:
    return Path(os.environ.get("MITORI_CACHE", Path.home() / ".cache" / "mitori" / "realdata"))


def wheel_root(version: str) -> Path:
    """The unzipped wheel of ``pose2sim==version`` (downloaded and unzipped on first use)."""
    cache = cache_dir()
    root = cache / f"pose2sim-{version}-py3-none-any"
    if (root / "Pose2Sim").is_dir():
        return root
    cache.mkdir(parents=True, exist_ok=True)
    wheel = cache / f"pose2sim-{version}-py3-none-any.whl"
    if not wheel.is_file():
        print(f"downloading pose2sim=={version} into {cache} ...", file=sys.stderr)
        subprocess.run([sys.executable, "-m", "pip", "download", "--no-deps", f"pose2sim=={version}", "-d",
                        str(cache), "-q"], check=True)
    tmp = root.with_name(root.name + ".partial")
    with zipfile.ZipFile(wheel) as zf:
        zf.extractall(tmp)
    tmp.rename(root)
    return root


def single_person() -> Path:
    """``Pose2Sim/Demo_SinglePerson`` of 0.10.49."""
    return wheel_root(SINGLE) / "Pose2Sim" / "Demo_SinglePerson"


def demo_0415() -> Path:
    """``Pose2Sim/Demo`` of 0.4.15."""
    return wheel_root(OPENPOSE) / "Pose2Sim" / "Demo"


def qualisys_file() -> Path:
    """The Qualisys calibration whose camera serials match the videos (``cam01..cam04``)."""
    return single_person() / "calibration" / "Calib.qca.txt"


def openpose_folders() -> dict[str, Path]:
    """``{cam01: .../pose/cam1_json, ...}``: the shipped OpenPose BODY_25B JSON, one folder per camera."""
    return {name: demo_0415() / "pose" / f"cam{i}_json" for i, name in enumerate(CAMERAS, start=1)}


def checkerboard_images(camera: str) -> list[Path]:
    return sorted((single_person() / "calibration" / "intrinsics" / f"int_{camera}_img").glob("*.jpg"))


def pose2sim_trc():
    """Pose2Sim's own 3D result as a ``Motion3D`` in the Qualisys world (z up): TRC (X, Y, Z) = world (Y, Z, X)."""
    from capture.keypoints import canonical_name
    from triangulate.formats import read_trc
    from triangulate.motion import Motion3D

    trc = read_trc(demo_0415() / "opensim" / "Balancing_for_IK.trc", y_up=False)
    xyz = trc.xyz[..., [2, 0, 1]]
    return Motion3D(xyz, tuple(canonical_name(n) for n in trc.joint_names), trc.fps, "pose2sim")


def detector_npz(detector: str) -> dict[str, Path] | None:
    """Cached detections of another benchmark (``BENCH_CACHE/<detector>/camXX.npz``, plain NPZ), if all exist."""
    paths = {name: BENCH_CACHE / detector / f"{name}.npz" for name in CAMERAS}
    return paths if all(p.is_file() for p in paths.values()) else None


def rigid_align(a: np.ndarray, b: np.ndarray, rounds: int = 3) -> np.ndarray:
    """``a (N, 3)`` moved by the rotation and translation that best fit it onto ``b (N, 3)`` (Kabsch, no scale).

    Rows with NaN are ignored; after the first fit, rows farther than 2.5 x the median distance are left out
    and the fit repeated (``rounds`` times in all), so that a few wrong detections do not tilt the alignment.
    """
    keep = np.isfinite(a).all(1) & np.isfinite(b).all(1)
    moved = a
    for _ in range(rounds):
        ca, cb = a[keep].mean(0), b[keep].mean(0)
        u, _, vt = np.linalg.svd((a[keep] - ca).T @ (b[keep] - cb))
        d = np.sign(np.linalg.det(u @ vt))
        R = (u @ np.diag([1, 1, d]) @ vt).T
        moved = (a - ca) @ R.T + cb
        dist = np.linalg.norm(moved - b, axis=1)
        keep = np.isfinite(dist) & (dist <= 2.5 * np.nanmedian(dist))
    return moved

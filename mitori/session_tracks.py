"""A trial's per-camera sources -> one tracks file: the ``tracks`` and ``sync`` steps of a session.

Each camera of a trial is a video or image folder (whose joints the ``detect`` step found first), or a
detector's keypoint output. The ``tracks`` step reads every camera with its own format, layout and frame rate,
keeps the joints every camera has, chooses the person consistent across cameras
(:func:`triangulate.people.choose_people`) and writes ``tracks/<trial>.npz``: the tracks NPZ of
:mod:`capture.keypoints.tracks2d` plus ``camera_fps (C,)``, each camera's frame rate. Triangulate (and sync)
read that one file.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from base.errors import ConfigError, InputError
from base.files import atomic_path
from capture.cameras.group import CameraGroup
from capture.keypoints import read_detections, tracks_from_detections
from capture.keypoints.person_detections import Detections
from capture.keypoints.readers import detect_format
from mitori.session_config import ASSUMED_FPS
from triangulate.people import choose_people

log = logging.getLogger(__name__)

FOOTAGE = ("video", "images")
_KEYPOINT_SUFFIXES = (".json", ".csv", ".h5", ".hdf5", ".hdf", ".npz")


def source_kind(path: Path, fmt: str = "auto") -> str:
    """What a camera's ``path`` holds: ``video``, ``images`` (footage to detect) or a keypoint format.

    ``fmt`` other than ``auto`` is taken as said (a folder for ``openpose`` and ``images``). A folder holding
    ``.json`` files is OpenPose output, one holding images is footage; a file's suffix decides otherwise.

    Raises:
        FileNotFoundError: no such file or folder.
        ValueError: a folder with neither, a file of no known kind, or a file where ``fmt`` needs a folder (or the
            reverse).
    """
    if not path.exists():
        raise FileNotFoundError(f"{path}: not found")
    if fmt != "auto":
        folder = fmt in ("openpose", "images")
        if path.is_dir() != folder:
            raise ValueError(f"{path}: format {fmt} is {'a folder' if folder else 'a file'}, this is "
                             f"{'a folder' if path.is_dir() else 'a file'}")
        return fmt
    if path.is_dir():
        suffixes = {p.suffix.lower() for p in path.iterdir() if p.is_file()}
        if ".json" in suffixes:
            return "openpose"
        from capture.footage import IMAGE_SUFFIXES  # OpenCV: only for footage

        if suffixes & set(IMAGE_SUFFIXES):
            return "images"
        raise ValueError(f"{path}: a folder with neither OpenPose .json files nor images")
    if path.suffix.lower() in _KEYPOINT_SUFFIXES:
        return detect_format(path)
    from capture.footage import VIDEO_SUFFIXES

    if path.suffix.lower() in VIDEO_SUFFIXES:
        return "video"
    raise ValueError(f"{path}: not a video ({', '.join(VIDEO_SUFFIXES)}), an image folder or a keypoint file "
                     f"({', '.join(_KEYPOINT_SUFFIXES)}, an OpenPose folder); set format")


def detect_camera(footage: str | os.PathLike, out_npz: str | os.PathLike, conf, label: str) -> dict:
    """The detect step of one trial camera: :func:`capture.detect.run.detect_footage` with a progress bar named
    ``label`` (on a terminal; cameras detected in parallel processes each draw their own)."""
    from tqdm import tqdm

    from capture.detect.batch import probe
    from capture.detect.run import detect_footage

    with tqdm(total=probe(footage, conf), desc=label, unit="frame", disable=None, leave=False) as bar:
        return detect_footage(footage, out_npz, conf, progress=bar.update)


def gather_tracks(calibration: str | os.PathLike, sources: Mapping[str, Mapping], output: str | os.PathLike, *,
                  trial: str, synced: bool) -> Path:
    """Read every camera's keypoints and write one tracks NPZ (see the module docstring).

    Args:
        calibration: the rig's calibration file; the cameras must be among its cameras.
        sources: ``{camera: {"path", "format", "layout", "fps"}}``: a keypoint file or folder in that format
            (``auto``: detected), its layout (``""``: by the data), its frame rate (None: recorded in the file,
            else :data:`ASSUMED_FPS` with a warning).
        output: the tracks NPZ to write (atomically).
        trial: the trial's name, for messages.
        synced: a sync step follows, so cameras may have different frame rates.

    Raises:
        ConfigError: different frame rates without sync, cameras the calibration lacks.
        FileNotFoundError, InputError: unreadable keypoints, no joint every camera has.
    """
    cameras = CameraGroup.load(calibration)
    unknown = [n for n in sources if n not in cameras.names]
    if unknown:
        raise ConfigError(f"trial {trial!r}: cameras {unknown} are not in the calibration (its cameras: "
                          f"{list(cameras.names)})", calibration)
    names = list(sources)
    dets, rates = [], {}
    for name in names:
        s = sources[name]
        path = Path(s["path"])
        fmt = None if s["format"] == "auto" else s["format"]
        dets.append(read_detections(path, fmt, s["layout"] or None))
        rates[name] = _frame_rate(path, s["fps"], name)
        _check_size(path, cameras, name)
    dets = _common_joints(dets, trial)
    if len(set(rates.values())) > 1 and not synced:
        raise ConfigError(f"trial {trial!r}: the cameras have different frame rates ({_rates(rates)}); set sync = "
                          "true so that they are aligned by time, or give the trial one fps")
    group = cameras.subset(names)
    tracks = tracks_from_detections(dets, names, rates[names[0]], group, choose_people)
    arrays = dict(xy=tracks.xy, score=tracks.score, joint_names=np.array(tracks.joint_names),
                  camera_names=np.array(tracks.camera_names), fps=np.float64(tracks.fps),
                  camera_fps=np.array([rates[n] for n in names], dtype=np.float64))
    output = Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(output) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, **arrays)
    log.info("trial %r: %d cameras, %d frames, %d joints -> %s", trial, len(names), tracks.n_frames,
             len(tracks.joint_names), output)
    return output


def camera_rates(tracks_npz: str | os.PathLike) -> dict[str, float]:
    """``{camera: fps}`` recorded by :func:`gather_tracks`."""
    with np.load(tracks_npz, allow_pickle=False) as data:
        return {str(n): float(r) for n, r in zip(data["camera_names"], data["camera_fps"])}


def sync_trial(conf, calibration: str | os.PathLike, tracks_npz: str | os.PathLike, output: str | os.PathLike
               ) -> Path:
    """The sync step on a gathered trial: each camera at its own frame rate -> ``offsets.json``."""
    from triangulate.sync_run import main

    return main(conf, calibration, tracks_npz, output, fps=camera_rates(tracks_npz))


def _rates(rates: Mapping[str, float]) -> str:
    return ", ".join(f"{n} {r:g}" for n, r in rates.items())


def _frame_rate(path: Path, given: float | None, camera: str) -> float:
    """The given rate, else the one the file records (detector NPZ), else :data:`ASSUMED_FPS` with a warning."""
    if given is not None:
        return float(given)
    recorded = _recorded(path, "fps")
    if recorded is not None and np.ndim(recorded) == 0 and np.isfinite(recorded) and recorded > 0:
        return float(recorded)
    log.warning("camera %s (%s): no frame rate given or recorded; assuming %g fps (set fps in the trial or the "
                "camera)", camera, path, ASSUMED_FPS)
    return ASSUMED_FPS


def _recorded(path: Path, key: str):
    if path.suffix.lower() != ".npz" or not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            return data[key][()] if key in data.files else None
    except (OSError, ValueError):
        return None


def _check_size(path: Path, cameras: CameraGroup, camera: str) -> None:
    """Footage narrower than the calibration's image (1080 vs 1088): used as a right/bottom crop, said so."""
    wh = _recorded(path, "image_wh")
    if wh is None or np.shape(wh) != (2,):
        return
    from capture.footage import match_calibration_size

    policy = match_calibration_size(wh, cameras.image_wh[cameras.names.index(camera)], f"camera {camera} ({path})")
    if policy.warning:
        log.warning("%s", policy.warning)


def _common_joints(dets: list[Detections], trial: str) -> list[Detections]:
    """The joints every camera has, in the first camera's order; a warning names the ones dropped."""
    common = [j for j in dets[0].joint_names if all(j in d.joint_names for d in dets[1:])]
    if not common:
        raise InputError(f"trial {trial!r}: no joint is in every camera's keypoints", dets[0].source)
    out = []
    for d in dets:
        dropped = [j for j in d.joint_names if j not in common]
        if dropped:
            log.warning("%s: joints %s are not in every camera of trial %r; not used", d.source, dropped, trial)
        idx = [d.joint_names.index(j) for j in common]
        out.append(Detections(d.xy[:, :, idx], d.score[:, :, idx], d.frames, tuple(common), d.source))
    return out

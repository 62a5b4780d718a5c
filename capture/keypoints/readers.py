"""The readers' front door: one keypoint source per camera -> ``Tracks2D``."""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np

from base.errors import InputError
from capture.cameras.group import CameraGroup
from capture.keypoints.coco import read_coco
from capture.keypoints.deeplabcut import read_deeplabcut
from capture.keypoints.layouts import SAME_SIZE, KeypointLayout, tell_apart
from capture.keypoints.openpose import read_openpose
from capture.keypoints.person_detections import Detections, check_span
from capture.keypoints.plain import read_plain_csv, read_plain_npz
from capture.keypoints.tracks2d import Tracks2D, load_tracks_npz

log = logging.getLogger(__name__)

FORMATS = ("openpose", "coco", "deeplabcut", "csv", "npz")

#: ``choose_people(xy (C, F, P, J, 2), score (C, F, P, J), cameras) -> (C, F)`` person indices.
PeopleChooser = Callable[[np.ndarray, np.ndarray, "CameraGroup | None"], np.ndarray]


def most_confident(xy: np.ndarray, score: np.ndarray, cameras: CameraGroup | None = None) -> np.ndarray:
    """``(C, F)`` the person with the highest total confidence per camera and frame (``cameras`` unused).

    Logs a warning when some frame holds several people: the choice then ignores geometry, which
    :func:`triangulate.choose_people` uses.
    """
    if score.shape[2] > 1 and np.any((np.isfinite(xy).all(-1).any(-1)).sum(2) > 1):
        log.warning("several people in a frame and no calibration: keeping the most confident person")
    return np.argmax(score.sum(-1), axis=2)


def pick(xy: np.ndarray, score: np.ndarray, chosen: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(C, F, P, J, 2)``, ``(C, F, P, J)`` and the ``(C, F)`` choice -> ``(C, F, J, 2)``, ``(C, F, J)``."""
    c, f = chosen.shape
    ci, fi = np.arange(c)[:, None], np.arange(f)[None]
    return xy[ci, fi, chosen], score[ci, fi, chosen]


def detect_format(path: str | os.PathLike) -> str:
    """``openpose`` (a folder), ``coco`` (.json), ``deeplabcut`` (.h5, or a CSV starting with ``scorer``),
    ``csv`` or ``npz``; InputError for anything else."""
    path = Path(path)
    suffix = path.suffix.lower()
    if path.is_dir():
        return "openpose"
    if suffix == ".json":
        return "coco"
    if suffix in (".h5", ".hdf5", ".hdf"):
        return "deeplabcut"
    if suffix == ".npz":
        return "npz"
    if suffix == ".csv":
        if not path.is_file():
            raise FileNotFoundError(f"{path}: keypoint file not found")
        with open(path, encoding="utf-8", errors="replace") as fh:
            first = fh.readline().split(",")[0].strip().lower()
        return "deeplabcut" if first == "scorer" else "csv"
    if not path.exists():
        raise FileNotFoundError(f"{path}: keypoint file or folder not found")
    raise InputError("unknown keypoint format: expected a folder of OpenPose JSON, .json, .csv, .h5 or .npz", path)


def read_detections(path: str | os.PathLike, fmt: str | None = None, layout: str | KeypointLayout | None = None,
                    joints=None) -> Detections:
    """One camera's detections from ``path`` in format ``fmt`` (default: :func:`detect_format`).

    An OpenPose or COCO-style file without ``layout`` is read in the layout of its keypoint count; where two
    layouts share the count (BODY_25 and BODY_25B) the data decides (:func:`~capture.keypoints.layouts.tell_apart`),
    or an InputError names the file and both candidates.
    """
    fmt = fmt or detect_format(path)
    if fmt in ("openpose", "coco"):
        read = read_openpose if fmt == "openpose" else read_coco
        if layout is not None:
            return read(path, layout, joints)
        return _by_the_data(read(path, None, None), joints)
    if fmt == "deeplabcut":
        return read_deeplabcut(path, joints)
    if fmt == "csv":
        return read_plain_csv(path, joints)
    if fmt == "npz":
        return read_plain_npz(path, joints)
    raise ValueError(f"unknown keypoint format {fmt!r}; expected one of {', '.join(FORMATS)}")


def _by_the_data(det: Detections, joints) -> Detections:
    """``det`` read in the default layout of its keypoint count, re-read in the layout the data shows where
    several layouts share that count (BODY_25 / BODY_25B: :func:`~capture.keypoints.layouts.tell_apart`).

    Raises:
        InputError: the data cannot tell the candidates apart (names the file and every candidate).
    """
    default = next((c[0] for c in SAME_SIZE.values() if set(det.joint_names) == set(c[0].output_joints())), None)
    if default is None:                                  # a count only one layout has
        return _subset(det, joints)
    raw = np.stack([det.xy[:, :, det.joint_names.index(j)] for j in default.joints], axis=2)   # file order
    raw_score = np.stack([det.score[:, :, det.joint_names.index(j)] for j in default.joints], axis=2)
    try:
        layout = tell_apart(raw.reshape(-1, default.size, 2), SAME_SIZE[default.size], det.source)
    except ValueError as exc:
        raise InputError(str(exc).removeprefix(f"{det.source}: "), det.source) from None
    log.info("%s: keypoint layout %s, told apart by the data", det.source, layout.name)
    names = layout.output_joints(joints)
    idx = layout.indices(names)
    return Detections(raw[:, :, idx], raw_score[:, :, idx], det.frames, names, det.source)


def _subset(det: Detections, joints) -> Detections:
    if joints is None:
        return det
    missing = [j for j in joints if j not in det.joint_names]
    if missing:
        raise InputError(f"no joints {missing}; the file has {list(det.joint_names)}", det.source)
    idx = [det.joint_names.index(j) for j in joints]
    return Detections(det.xy[:, :, idx], det.score[:, :, idx], det.frames, tuple(joints), det.source)


def tracks_from_detections(detections: Sequence[Detections], camera_names: Sequence[str], fps: float,
                           cameras: CameraGroup | None = None, choose_people: PeopleChooser | None = None
                           ) -> Tracks2D:
    """Align cameras by frame number and choose one person per camera and frame.

    Frames run from the smallest to the largest frame number of any camera; a frame a camera lacks is NaN.
    ``choose_people`` (default :func:`most_confident`) picks the person; :func:`triangulate.choose_people`
    with ``cameras`` (in the order of ``detections``) picks the person consistent across cameras.

    Raises:
        InputError: the cameras' files name different joints.
    """
    first = detections[0]
    for det in detections[1:]:
        if det.joint_names != first.joint_names:
            raise InputError(f"joints {list(det.joint_names)} differ from {list(first.joint_names)} of "
                             f"{first.source}; pass the same layout (or joints=) for every camera", det.source)
    numbers = [d.frames for d in detections if d.frames.size]
    start = min(int(n[0]) for n in numbers) if numbers else 0
    if numbers:  # the cameras' frames together must not size a mostly empty array either
        check_span(start, max(int(n[-1]) for n in numbers), max(n.size for n in numbers), detections[0].source)
    n_frames = (max(int(n[-1]) for n in numbers) - start + 1) if numbers else 0
    n_people = max(d.xy.shape[1] for d in detections)
    j = len(first.joint_names)
    xy = np.full((len(detections), n_frames, n_people, j, 2), np.nan)
    score = np.zeros(xy.shape[:-1])
    for c, det in enumerate(detections):
        rows = det.frames - start
        xy[c, rows, :det.xy.shape[1]] = det.xy
        score[c, rows, :det.xy.shape[1]] = det.score
    if start:
        log.info("frame numbers start at %d; frame index 0 is frame %d", start, start)
    chosen = (choose_people or most_confident)(xy, score, cameras)
    xy, score = pick(xy, score, chosen)
    return Tracks2D(xy, score, first.joint_names, tuple(camera_names), fps)


def read_tracks(sources, *, fps: float = 30.0, layout: str | KeypointLayout | None = None, joints=None,
                cameras: CameraGroup | None = None, fmt: str | None = None,
                choose_people: PeopleChooser | None = None) -> Tracks2D:
    """Read 2D keypoint tracks, one source per camera.

    Args:
        sources: a sequence of paths (the i-th belongs to the i-th camera of ``cameras``, or is named after
            its file or folder), or a mapping ``{camera name: path}``, or one path to a tracks ``.npz`` that
            holds every camera (``xy (C, F, J, 2)``, ``camera_names``; see :mod:`capture.keypoints.tracks2d`).
        fps: frames per second (detector outputs do not record it).
        layout: keypoint layout for OpenPose and COCO-style files (``BODY_25B``, ...); default: by the keypoint
            count, and where two layouts share it (BODY_25, BODY_25B) by the data, else an InputError.
        joints: canonical joints to keep (default: all the layout names).
        cameras: the calibrated cameras; names unnamed sources and is handed to ``choose_people``.
        fmt: force a format (see :data:`FORMATS`) instead of detecting it per path.
        choose_people: who is kept where a frame holds several people (default :func:`most_confident`);
            pass :func:`triangulate.choose_people` to pick the person consistent across ``cameras``.

    Raises:
        FileNotFoundError, InputError: unreadable or malformed sources (names the file and frame).
        ValueError: more sources than cameras, or a named camera the calibration lacks.
    """
    if isinstance(sources, (str, os.PathLike)):
        if Path(sources).suffix.lower() == ".npz" and _is_tracks_npz(sources):
            return load_tracks_npz(sources)
        sources = [sources]
    names, paths = _names_and_paths(sources, cameras)
    detections = [read_detections(p, fmt, layout, joints) for p in paths]
    group = cameras.subset(names) if cameras is not None else None
    return tracks_from_detections(detections, names, fps, group, choose_people)


def _is_tracks_npz(path) -> bool:
    import zipfile

    try:
        with zipfile.ZipFile(path) as zf:
            return "camera_names.npy" in zf.namelist()
    except (OSError, zipfile.BadZipFile):
        return False


def _names_and_paths(sources, cameras: CameraGroup | None):
    if isinstance(sources, Mapping):
        names, paths = [str(k) for k in sources], [Path(v) for v in sources.values()]
    else:
        paths = [Path(p) for p in sources]
        if cameras is not None:
            if len(paths) > len(cameras):
                raise ValueError(f"{len(paths)} keypoint sources but the calibration has {len(cameras)} cameras "
                                 f"({list(cameras.names)})")
            names = list(cameras.names[:len(paths)])
        else:
            names = [p.stem for p in paths]
    if not paths:
        raise ValueError("no keypoint sources given")
    if cameras is not None:
        unknown = [n for n in names if n not in cameras.names]
        if unknown:
            raise ValueError(f"cameras {unknown} are not in the calibration (cameras: {list(cameras.names)})")
    return names, paths

"""Qualisys Track Manager calibration files (``.qca`` XML, often shipped as ``.qca.txt``) -> camera fields.

A ``.qca`` holds one ``<camera>`` per camera under ``<calibration><cameras>``::

    <camera active="1" serial="cam_01" ...>
      <fov_video left="0" top="0" right="1087" bottom="1919"/>       # the video image inside the sensor, px
      <transform x=".." y=".." z=".." r11=".." ... r33=".."/>        # camera centre (mm), rotation
      <intrinsic focalLengthU=".." focalLengthV=".." centerPointU=".." centerPointV=".."
                 radialDistortion1..3=".." tangentalDistortion1..2=".."/>
    </camera>

Conventions (those of Pose2Sim's converter, which this reader reproduces to 1.4e-15 on the demo file):

- pixel quantities are sub-pixels, 64 per pixel: ``fx = focalLengthU / 64``; the principal point is
  ``centerPointU / 64 - fov_video.left`` (and V / top), since the video image is a window of the sensor;
- the image size is the ``fov_video`` window, ``(right - left + 1, bottom - top + 1)``;
- ``r11..r33`` read row by row give ``M``, whose transpose is camera -> world; ``x, y, z`` is the camera centre
  in millimetres. World -> camera is ``R = M``, ``t = -M C``;
- Qualisys's camera looks down its -z axis with y up; OpenCV's looks down +z with y down, so
  ``cam_from_world = diag(1, -1, -1) [M | -M C]``, in metres.

Distortion: the file's ``k1, k2, p1, p2`` (and ``k3``) are used as they are (``distortion="raw"``, the
default). Pose2Sim's converter divides ``k1, k2, p1, p2`` by 64 like the pixel quantities; the demo's
checkerboard images support the raw values (``docs/qualisys.md``, ``benchmarks/real_pose2sim.py``): OpenCV
fitting ``k1, k2`` with the Qualisys focal length and principal point held fixed finds k1 = -0.022..-0.085,
k2 = 0.03..0.33 in the 4 cameras, the magnitude of the raw values (k1 ~ -0.047, k2 ~ 0.137), not of the
divided ones (-0.0007, 0.002, i.e. no distortion); with the board poses free the raw reading reprojects the
corners better in 3 of 4 cameras (by 0.03-0.06 px: the boards stay near the centre, where the readings differ
by 0.2-0.55 px; at the image corners they differ by 5-9 px). Pass ``distortion="pose2sim"`` to reproduce
Pose2Sim's TOML.

Errors are ``ConfigError`` (exit code 2) naming the file, the camera and the attribute. This module reads the
fields of a camera group; :func:`capture.cameras.group.load_qualisys` (and ``CameraGroup.load`` /
``load_calibration`` for any ``.qca`` name) build the :class:`~capture.cameras.group.CameraGroup`, so the two
modules never import each other.
"""

from __future__ import annotations

import logging
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from base.errors import ConfigError

log = logging.getLogger(__name__)

SUBPIXELS_PER_PIXEL = 64.0
DISTORTION_READINGS = ("raw", "pose2sim")
_QUALISYS_TO_OPENCV = np.diag([1.0, -1.0, -1.0])     # y up, looking down -z  ->  y down, looking down +z
_MIN_CAMERA_SPREAD_M = 0.01   # camera centres closer than this together: the file is not in millimetres
_ROTATION_TOL = 1e-4          # files print rotations to ~6-16 digits; beyond this it is not a rotation


def is_qualisys_path(path: str | os.PathLike) -> bool:
    """True for names ending ``.qca`` or ``.qca.txt`` (case-insensitive)."""
    name = Path(path).name.lower()
    return name.endswith(".qca") or name.endswith(".qca.txt")


def read_qualisys(path: str | os.PathLike, distortion: str = "raw") -> dict:
    """Read a Qualisys ``.qca`` calibration into the fields of a camera group (conventions: module docstring).

    Args:
        path: the ``.qca`` / ``.qca.txt`` XML file.
        distortion: ``"raw"`` (the file's coefficients as they are, the default) or ``"pose2sim"`` (k1, k2,
            p1, p2 divided by 64, as Pose2Sim's converter does; k3 is then 0 as in its TOML).

    Returns:
        ``{"names", "K", "dist", "cam_from_world", "image_wh", "fisheye"}``: the active cameras in file order,
        named by their ``serial``; OpenCV pinhole model, metres.

    Raises:
        FileNotFoundError: no such file.
        ConfigError: not XML (or truncated), no cameras, a missing or non-numeric attribute, a rotation that
            is not one, implausible units (names the file, camera and attribute).
    """
    if distortion not in DISTORTION_READINGS:
        raise ConfigError(f"distortion: expected one of {DISTORTION_READINGS}, got {distortion!r}")
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: calibration file not found")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ConfigError(f"not a valid Qualisys XML file, truncated? ({exc})", path) from None
    if root.tag != "calibration":
        raise ConfigError(f"expected a Qualisys <calibration> root element, found <{root.tag}>", path)
    cameras = root.findall("cameras/camera")
    if not cameras:
        raise ConfigError("no <camera> elements under <cameras>", path)
    inactive = [c.get("serial", "?") for c in cameras if c.get("active", "1").strip() == "0"]
    if inactive:
        log.warning("%s: skipping inactive cameras %s", path, inactive)
    read = [_read_camera(path, i, cam, distortion) for i, cam in enumerate(cameras)
            if cam.get("active", "1").strip() != "0"]
    if not read:
        raise ConfigError("every camera is inactive (active=\"0\")", path)
    names = [r[0] for r in read]
    if len(set(names)) != len(names):
        raise ConfigError(f"camera serials must be unique, got {names}", path)
    centres = np.stack([r[5] for r in read])
    if len(read) > 1 and np.ptp(centres, axis=0).max() < _MIN_CAMERA_SPREAD_M:
        raise ConfigError(f"all camera centres lie within {1000 * np.ptp(centres, axis=0).max():.2f} mm of each "
                          "other: <transform> x, y, z must be millimetres (metres given?)", path)
    return {"names": tuple(names), "K": np.stack([r[1] for r in read]), "dist": np.stack([r[2] for r in read]),
            "cam_from_world": np.stack([r[3] for r in read]), "image_wh": np.stack([r[4] for r in read]),
            "fisheye": False}


def _number(path, where: str, element, key: str) -> float:
    if element is None:
        raise ConfigError(f"{where}: missing element", path)
    text = element.get(key)
    if text is None:
        raise ConfigError(f"{where}: missing attribute {key!r}", path)
    try:
        value = float(text)
    except ValueError:
        raise ConfigError(f"{where}.{key}: expected a number, got {text!r}", path) from None
    if not np.isfinite(value):
        raise ConfigError(f"{where}.{key}: expected a finite number, got {text!r}", path)
    return value


def _read_camera(path, index: int, cam, distortion: str):
    """One ``<camera>`` -> (name, K, dist (5,), cam_from_world (3, 4), image_wh (2,), centre (3,) metres)."""
    name = (cam.get("serial") or "").strip()
    if not name:
        raise ConfigError(f"camera {index}: missing 'serial' (the camera's name)", path)
    where = f"camera {name!r}"
    fov, intrinsic, transform = cam.find("fov_video"), cam.find("intrinsic"), cam.find("transform")
    left, top, right, bottom = (_number(path, f"{where} <fov_video>", fov, k)
                                for k in ("left", "top", "right", "bottom"))
    wh = np.array([right - left + 1, bottom - top + 1])
    if np.any(wh <= 0):
        raise ConfigError(f"{where} <fov_video>: right/bottom must not be left of/above left/top", path)
    K = _intrinsics(path, where, intrinsic, left, top, wh)
    dist = _distortion(path, where, intrinsic, distortion)
    pose, centre = _pose(path, where, transform)
    return name, K, dist, pose, wh, centre


def _intrinsics(path, where: str, intrinsic, left: float, top: float, wh: np.ndarray) -> np.ndarray:
    tag = f"{where} <intrinsic>"
    fx, fy, cu, cv = (_number(path, tag, intrinsic, k) / SUBPIXELS_PER_PIXEL
                      for k in ("focalLengthU", "focalLengthV", "centerPointU", "centerPointV"))
    cx, cy = cu - left, cv - top
    if min(fx, fy) < 0.1 * wh.max():
        raise ConfigError(f"{tag}: focal length {min(fx, fy):.3g} px after dividing by {SUBPIXELS_PER_PIXEL:g} "
                          f"is implausible for a {wh[0]:g} x {wh[1]:g} image: focalLengthU/V must be sub-pixels",
                          path)
    if not (0 <= cx <= wh[0] and 0 <= cy <= wh[1]):
        raise ConfigError(f"{tag}: principal point ({cx:.1f}, {cy:.1f}) px lies outside the {wh[0]:g} x "
                          f"{wh[1]:g} video image: centerPointU/V must be sub-pixels of the sensor", path)
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


def _distortion(path, where: str, intrinsic, reading: str) -> np.ndarray:
    tag = f"{where} <intrinsic>"
    k1, k2, p1, p2 = (_number(path, tag, intrinsic, k) for k in
                      ("radialDistortion1", "radialDistortion2", "tangentalDistortion1", "tangentalDistortion2"))
    k3 = _number(path, tag, intrinsic, "radialDistortion3") if intrinsic.get("radialDistortion3") else 0.0
    if reading == "pose2sim":
        return np.array([k1, k2, p1, p2, 0.0]) / np.array([SUBPIXELS_PER_PIXEL] * 4 + [1.0])
    return np.array([k1, k2, p1, p2, k3])


def _pose(path, where: str, transform) -> tuple[np.ndarray, np.ndarray]:
    tag = f"{where} <transform>"
    M = np.array([[_number(path, tag, transform, f"r{i}{j}") for j in (1, 2, 3)] for i in (1, 2, 3)])
    centre = np.array([_number(path, tag, transform, k) for k in ("x", "y", "z")]) / 1000.0
    deviation = np.abs(M @ M.T - np.eye(3)).max()
    if deviation > _ROTATION_TOL or np.linalg.det(M) <= 0:
        raise ConfigError(f"{tag}: r11..r33 are not a rotation (|M M^T - I| = {deviation:.2g}, "
                          f"det = {np.linalg.det(M):.3g})", path)
    u, _, vt = np.linalg.svd(M)     # the nearest rotation: files print 6-16 digits
    M = u @ vt
    R = _QUALISYS_TO_OPENCV @ M
    return np.hstack([R, (-R @ centre)[:, None]]), centre

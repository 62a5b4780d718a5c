"""OpenCV FileStorage YAML calibrations in the ``intri.yml`` / ``extri.yml`` style (EasyMocap and others).

``intri.yml``::

    names: [cam_0, cam_1]            # optional; otherwise taken from the K_<name> keys, in file order
    K_cam_0: !!opencv-matrix 3x3     # pixels
    dist_cam_0: !!opencv-matrix 1x5  # (k1, k2, p1, p2, k3); 1x4 is fisheye when fisheye: 1 (or pinhole k3 = 0)
    W_cam_0: 1920                    # optional image size, pixels (or image_wh given to the reader)
    H_cam_0: 1080

``extri.yml``: ``R_<name>`` (3x1 Rodrigues) or ``Rot_<name>`` (3x3), and ``T_<name>`` (3x1, metres), world to camera.

Problems are ``ConfigError`` (exit code 2) naming the file and the key. OpenCV's parser reports a malformed
file with an exception and a message on file descriptor 2; both are turned into one ConfigError.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from base.errors import ConfigError
from base.files import atomic_path, quiet_fd2
from capture.cameras.group import CameraGroup


def _open(path: Path) -> cv2.FileStorage:
    if not path.is_file():
        raise FileNotFoundError(f"{path}: calibration file not found")
    if path.stat().st_size == 0:
        raise ConfigError("calibration file is empty", path)
    try:
        with quiet_fd2():
            fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_FORMAT_YAML)
    except (cv2.error, SystemError) as exc:  # a parse failure surfaces as either, depending on where it happens
        lines = str(exc).strip().splitlines() if isinstance(exc, cv2.error) else []
        detail = lines[-1] if lines else "the YAML parser rejected it"
        raise ConfigError(f"not a valid OpenCV YAML file ({detail})", path) from None
    if not fs.isOpened():
        raise ConfigError("not a valid OpenCV YAML file", path)
    return fs


def _matrix(fs, path, key, shapes) -> np.ndarray | None:
    node = fs.getNode(key)
    if node.empty():
        return None
    try:
        mat = node.mat()
    except cv2.error:
        mat = None
    if mat is None:
        raise ConfigError(f"{key} must be an !!opencv-matrix with rows, cols, dt and data (truncated file?)", path)
    mat = np.asarray(mat, float)
    if mat.size not in [int(np.prod(s)) for s in shapes] or not np.all(np.isfinite(mat)):
        raise ConfigError(f"{key} must be a finite matrix of shape {' or '.join(map(str, shapes))}, got {mat.shape}",
                          path)
    return mat


def _names(fs, path) -> list[str]:
    node = fs.getNode("names")
    if not node.empty():
        names = [node.at(i).string() for i in range(node.size())]
    else:
        names = [k[2:] for k in fs.root().keys() if k.startswith("K_")]
    if not names or not all(names):
        raise ConfigError("no cameras found (expected names: [...] or K_<name> matrices)", path)
    return names


def _size(fs, path, name, image_wh):
    w, h = fs.getNode(f"W_{name}"), fs.getNode(f"H_{name}")
    if not w.empty() and not h.empty():
        return [w.real(), h.real()]
    if image_wh is None:
        raise ConfigError(f"no image size for camera {name!r} (W_{name}/H_{name}); pass image_wh", path)
    return list(image_wh)


def load_opencv_yaml(intri: str | os.PathLike, extri: str | os.PathLike | None = None,
                     image_wh=None) -> CameraGroup:
    """Read ``intri.yml`` (and ``extri.yml``; identity poses without it) into a :class:`CameraGroup`.

    Args:
        intri: the intrinsics file.
        extri: the extrinsics file, or None.
        image_wh: ``(width, height)`` pixels for cameras whose size the file does not give.

    Raises:
        FileNotFoundError: a file is missing.
        ConfigError: malformed YAML, a missing key, or a matrix of the wrong shape.
    """
    intri = Path(intri)
    fs = _open(intri)
    names = _names(fs, intri)
    fisheye = bool(fs.getNode("fisheye").real()) if not fs.getNode("fisheye").empty() else False
    Ks, dists, sizes = [], [], []
    for name in names:
        K = _matrix(fs, intri, f"K_{name}", [(3, 3)])
        dist = _matrix(fs, intri, f"dist_{name}", [(4,), (5,)])
        if K is None or dist is None:
            raise ConfigError(f"camera {name!r} needs K_{name} and dist_{name}", intri)
        dist = dist.ravel()
        if fisheye and dist.size != 4:
            raise ConfigError(f"dist_{name}: a fisheye camera needs 4 coefficients, got {dist.size}", intri)
        Ks.append(K.reshape(3, 3))
        dists.append(dist if fisheye or dist.size == 5 else np.append(dist, 0.0))
        sizes.append(_size(fs, intri, name, image_wh))
    fs.release()
    poses = _poses(Path(extri), names) if extri is not None else np.tile(np.eye(3, 4), (len(names), 1, 1))
    try:
        return CameraGroup(tuple(names), np.array(Ks), np.array(dists), poses, np.array(sizes, float), fisheye)
    except ValueError as exc:
        raise ConfigError(str(exc), intri) from None


def _poses(path: Path, names) -> np.ndarray:
    fs = _open(path)
    poses = []
    for name in names:
        rot = _matrix(fs, path, f"Rot_{name}", [(3, 3)])
        rvec = _matrix(fs, path, f"R_{name}", [(3, 1)]) if rot is None else None
        t = _matrix(fs, path, f"T_{name}", [(3, 1)])
        if (rot is None and rvec is None) or t is None:
            raise ConfigError(f"camera {name!r} needs R_{name} (or Rot_{name}) and T_{name}", path)
        R = rot.reshape(3, 3) if rot is not None else cv2.Rodrigues(rvec.reshape(3, 1))[0]
        poses.append(np.hstack([R, t.reshape(3, 1)]))
    fs.release()
    return np.array(poses)


def _write(path: Path, fill) -> None:
    with atomic_path(path) as tmp:
        fs = cv2.FileStorage(str(tmp), cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_FORMAT_YAML)
        fill(fs)
        fs.release()


def save_opencv_yaml(cameras: CameraGroup, intri: str | os.PathLike, extri: str | os.PathLike) -> None:
    """Write ``cameras`` as ``intri.yml`` and ``extri.yml`` (atomically)."""
    def fill_intri(fs):
        fs.write("names", list(cameras.names))
        fs.write("fisheye", int(cameras.fisheye))
        for i, name in enumerate(cameras.names):
            fs.write(f"K_{name}", np.asarray(cameras.K[i]))
            fs.write(f"dist_{name}", np.asarray(cameras.dist[i])[None])
            fs.write(f"W_{name}", int(cameras.image_wh[i, 0]))
            fs.write(f"H_{name}", int(cameras.image_wh[i, 1]))

    def fill_extri(fs):
        fs.write("names", list(cameras.names))
        for i, name in enumerate(cameras.names):
            fs.write(f"R_{name}", cv2.Rodrigues(np.asarray(cameras.R[i]))[0])
            fs.write(f"Rot_{name}", np.asarray(cameras.R[i]))
            fs.write(f"T_{name}", np.asarray(cameras.t[i])[:, None])

    _write(Path(intri), fill_intri)
    _write(Path(extri), fill_extri)

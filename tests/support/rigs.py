"""Test helpers: small seeded camera rigs built independently of the code under test."""

from __future__ import annotations

import numpy as np

from capture.cameras.group import CameraGroup


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """cam_from_world (3, 4) of an OpenCV camera (x right, y down, z forward) at ``eye`` looking at ``target``."""
    eye, target, up = map(np.asarray, (eye, target, up))
    z = target - eye
    z = z / np.linalg.norm(z)
    x = np.cross(z, up)
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return np.hstack([R, (-R @ eye)[:, None]])


def make_rig(n_cameras: int, seed: int = 0, k1: float = -0.2, fisheye: bool = False,
             radius: float = 4.0) -> CameraGroup:
    """A ring of ``n_cameras`` looking at (0, 0, 1), with seeded jitter and lens distortion."""
    rng = np.random.default_rng(seed)
    az = np.linspace(0, 2 * np.pi, n_cameras, endpoint=False) + rng.uniform(-0.2, 0.2, n_cameras)
    poses, Ks, dists = [], [], []
    for a in az:
        eye = np.array([radius * np.cos(a), radius * np.sin(a), rng.uniform(1.0, 2.5)])
        poses.append(look_at(eye, (0.0, 0.0, 1.0) + rng.normal(0, 0.1, 3)))
        f = rng.uniform(1100, 1600)
        Ks.append([[f, 0, 960 + rng.uniform(-20, 20)], [0, f * rng.uniform(0.99, 1.01), 540 + rng.uniform(-20, 20)],
                   [0, 0, 1]])
        if fisheye:
            dists.append([0.05, -0.01, 0.002, -0.0005] * rng.uniform(0.5, 1.5, 4))
        else:
            dists.append([k1, 0.05, rng.uniform(-1e-3, 1e-3), rng.uniform(-1e-3, 1e-3), -0.01])
    return CameraGroup(tuple(f"cam_{i}" for i in range(n_cameras)), np.array(Ks), np.array(dists),
                       np.array(poses), np.tile([1920.0, 1080.0], (n_cameras, 1)), fisheye)

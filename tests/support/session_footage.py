"""Footage for session tests: each camera's video is one flat grey level; a backend that reads the level (the
camera) and the frame time, and 'detects' the exact projection of a known swing into that camera."""

from __future__ import annotations

import functools

import numpy as np

from capture.detect.backend import People
from mitori.synthetic import batting_swing, body_proportions, ring_rig

FPS = 30.0
LEVELS = (40, 90, 140, 190)             # grey level of camera c's frames


@functools.lru_cache(maxsize=1)
def scene():
    """The rig (4 cameras, 160x120 images) and the swing (COCO-17, metres) the footage shows."""
    rig = ring_rig(4, image_wh=(160, 120), focal_px=110.0, k1=0.0, seed=3)
    return rig, batting_swing(body_proportions(1.75), fps=FPS, duration_s=0.5)


def write_videos(folder) -> list:
    """One MJPG video per camera, ``folder/<camera>.avi``: 12 flat frames at its grey level."""
    import cv2

    rig, _ = scene()
    paths = []
    for name, level in zip(rig.names, LEVELS):
        path = folder / f"{name}.avi"
        writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), FPS, (160, 120))
        for _ in range(12):
            writer.write(np.full((120, 160, 3), level, np.uint8))
        writer.release()
        paths.append(path)
    return paths


class Projected:
    """The camera from the image's grey level, the frame from its time: the swing's joints in that camera."""

    name = "projected"

    def __init__(self):
        self.joint_names = scene()[1].joint_names

    def detect(self, image, tracked, wanted, time_s):
        rig, swing = scene()
        camera = int(np.argmin([abs(float(image.mean()) - v) for v in LEVELS]))
        frame = int(round(time_s * FPS))
        xy = rig.subset([rig.names[camera]]).project(swing.xyz[frame])[0]
        j = len(self.joint_names)
        return People(xy[None], np.full((1, j), 0.9), np.ones(1), np.full((1, 4), np.nan))


def projected(conf):
    return Projected()

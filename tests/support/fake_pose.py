"""Pose backends for tests: scripted results per frame, and a tiny deterministic one for the CLI."""

from __future__ import annotations

import numpy as np

from capture.detect.backend import People

JOINTS = ("nose", "left_shoulder", "right_shoulder", "left_hip", "right_hip")


def person(centre, size: float = 100.0, score: float = 0.9) -> People:
    """One person: five joints around ``centre`` (pixels) spanning ``size``."""
    offsets = np.array([[0, -0.5], [0.2, -0.3], [-0.2, -0.3], [0.15, 0.2], [-0.15, 0.2]]) * size
    xy = np.asarray(centre, float) + offsets
    return People(xy[None], np.full((1, len(JOINTS)), score), np.array([score]),
                  np.array([[centre[0], centre[1], size * 1.25, 0.0]]))


class ScriptedBackend:
    """Returns ``script[k]`` (a list of People) at the k-th call; records the ``tracked`` it was given."""

    name = "scripted"
    joint_names = JOINTS

    def __init__(self, script):
        self.script = list(script)
        self.calls = 0
        self.tracked = []
        self.times = []

    def detect(self, image, tracked, wanted, time_s):
        self.times.append(time_s)
        self.tracked.append(tracked)
        found = self.script[self.calls]
        self.calls += 1
        return People.stack(found, len(JOINTS))


class BrightSpot:
    """Finds one 'person' centred on the brightest pixel of the image (deterministic, for CLI tests)."""

    name = "bright_spot"
    joint_names = JOINTS

    def detect(self, image, tracked, wanted, time_s):
        grey = image.sum(-1)
        y, x = np.unravel_index(np.argmax(grey), grey.shape)
        return person((float(x), float(y)), size=20.0)


def bright_spot(conf):
    return BrightSpot()


def not_a_backend(conf):
    return object()


class Fixed:
    """'Finds' one person at fixed pixels of whatever image it is given; records each image's ``(H, W)``."""

    name = "fixed"

    def __init__(self, joint_names, xy, score: float = 0.9):
        self.joint_names = tuple(joint_names)
        self.xy = np.asarray(xy, float).reshape(1, len(self.joint_names), 2)
        self.score = score
        self.shapes = []

    def detect(self, image, tracked, wanted, time_s):
        self.shapes.append(image.shape[:2])
        j = len(self.joint_names)
        return People(self.xy.copy(), np.full((1, j), self.score), np.ones(1), np.full((1, 4), np.nan))


class BrightSquares:
    """Finds a 'person' in every white (255) square of the image: its five joints at fixed places inside the
    square, which spans ``size`` = the square's side (so a person's place and size are known exactly)."""

    name = "bright_squares"
    joint_names = JOINTS

    def __init__(self):
        self.shapes = []

    def detect(self, image, tracked, wanted, time_s):
        import cv2

        self.shapes.append(image.shape[:2])
        mask = (image == 255).all(-1).astype(np.uint8)
        count, _, stats, _ = cv2.connectedComponentsWithStats(mask)
        found = [person((x + (w - 1) / 2, y + (h - 1) / 2), size=float(w)) for x, y, w, h, _ in stats[1:count]]
        return People.stack(found[:wanted], len(JOINTS))

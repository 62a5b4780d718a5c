"""Synthetic multi-motion libraries and broadcast queries: METHOD.md's matching protocol, for the match
benchmark and tests.

Motions: the batting swing and squat of :mod:`mitori.synthetic`, plus a jumping jack built here from
:class:`~mitori.synthetic.BodyPose` joint rotations. Every draw is seeded.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from base.joints import COCO17, LIMB_JOINTS, mirror_name
from mitori.synthetic import (
    ROTATION_JOINTS,
    BodyPose,
    batting_swing,
    body_proportions,
    broadcast_camera,
    perform,
    rotation_zyx,
    squat,
)
from mitori.synthetic.posing import REFERENCE_BODY
from triangulate.motion import Motion3D

QUERY_SEGMENTS = ("upper_arm", "forearm", "thigh", "shank", "trunk", "shoulder_width", "hip_width")


def _pose(fps, duration_s, angles, root_z):
    """BodyPose from ``angles: joint -> (yaw, pitch, roll) (F,) arrays`` (rad), facing +x."""
    f = len(root_z)
    rot = np.broadcast_to(np.eye(3), (f, len(ROTATION_JOINTS), 3, 3)).copy()
    for name, (y, p, r) in angles.items():
        rot[:, ROTATION_JOINTS.index(name)] = rotation_zyx(y, p, r)
    return BodyPose(np.stack([np.zeros(f), np.zeros(f), root_z], 1), np.broadcast_to(np.eye(3), (f, 3, 3)), rot)


def jumping_jack(body, fps=60.0, duration_s=2.0, seed=0, name="jumping_jack") -> Motion3D:
    """One jumping jack, not the same both ways: arms rise sideways to overhead and come down in front; legs
    apart on the way up, together on the way down."""
    rng = np.random.default_rng(seed)
    t = np.arange(round(fps * duration_s)) / fps / duration_s + rng.normal(0, 0.002)
    up = np.clip(t / 0.45, 0, 1)                       # 0 -> 1 while rising
    down = np.clip((t - 0.5) / 0.45, 0, 1)             # 0 -> 1 while coming down
    amp = 1 + rng.normal(0, 0.03)
    raise_ = amp * 2.8 * np.sin(np.pi / 2 * up) * (1 - down)
    front = amp * 2.8 * np.sin(np.pi / 2 * (1 - down)) * (down > 0)
    legs = 0.4 * np.sin(np.pi * up) * (1 - down)
    z = np.zeros_like(t)
    a = {"left_shoulder": (z, -front, 0.1 + raise_), "right_shoulder": (z, -front, -0.1 - raise_),
         "left_elbow": (z, -0.2 - 0.3 * down, z), "right_elbow": (z, -0.2 - 0.3 * down, z),
         "left_hip": (z, -0.3 * down, legs), "right_hip": (z, -0.3 * down, -legs),
         "left_knee": (z, 0.1 + 0.5 * down, z), "right_knee": (z, 0.1 + 0.5 * down, z),
         "trunk": (z, 0.05 + 0.2 * down, z)}
    pose = _pose(fps, duration_s, a, 0.9 + z)
    return Motion3D(perform(body, pose, ("left_ankle", "right_ankle")), COCO17, fps, name)


def performances(body, seed: int) -> list[Motion3D]:
    """The three motions performed by ``body`` (variation ``seed``)."""
    return [batting_swing(body, seed=seed, name="swing"), squat(body, seed=seed, name="squat"),
            jumping_jack(body, seed=seed)]


def query_body(rng: np.random.Generator):
    """A differently proportioned performer: each segment x U(0.85, 1.15)."""
    return body_proportions(1.75, dict(zip(QUERY_SEGMENTS, rng.uniform(0.85, 1.15, len(QUERY_SEGMENTS)))))


@dataclass(frozen=True)
class Query:
    """One broadcast query: the clicks and the truth."""

    motion: str
    frame: int                 # original frame index in the motion
    truth: np.ndarray          # (17, 3) metres
    names: tuple[str, ...]     # clicked joints (labels as the clicker gave them)
    xy: np.ndarray             # (k, 2) px
    image_wh: tuple[int, int]
    swapped: bool
    rotation: np.ndarray       # (3, 3) the camera's true cam_from_world rotation


def random_camera(rng, target):
    """A broadcast camera: azimuth U(0, 360), elevation U(-10, 30) deg, 50-150 m away, the body 300-600 px tall."""
    return broadcast_camera(azimuth_deg=rng.uniform(0, 360), elevation_deg=rng.uniform(-10, 30),
                            distance_m=rng.uniform(50, 150), body_height_px=rng.uniform(300, 600),
                            target=target + rng.normal(0, 0.2, 3))


def make_query(rng, motion: Motion3D, frame: int, noise_px: float, max_missing: int = 2,
               swap_rate: float = 0.05, camera=None) -> Query:
    """Clicks of ``motion`` frame ``frame``: full perspective, Gaussian noise, 0..max_missing missing, swaps."""
    truth = motion.xyz[frame]
    camera = camera or random_camera(rng, truth[[COCO17.index("left_hip"), COCO17.index("right_hip")]].mean(0))
    idx = [COCO17.index(j) for j in LIMB_JOINTS]
    xy = camera.project(truth[idx])[0] + rng.normal(0, noise_px, (len(idx), 2))
    w, h = camera.image_wh[0]
    xy = np.clip(xy, -0.5, np.array([w, h]) - 0.51)
    keep = np.sort(rng.permutation(len(idx))[: len(idx) - rng.integers(0, max_missing + 1)])
    names = tuple(LIMB_JOINTS[i] for i in keep)
    swapped = bool(rng.random() < swap_rate)
    if swapped:
        names = tuple(mirror_name(n) for n in names)
    return Query(motion.name, frame, truth, names, xy[keep], (int(w), int(h)), swapped,
                 np.asarray(camera.cam_from_world)[0, :, :3].copy())


def held_out_scene(seed: int = 0):
    """Library: the reference body's performances (variation ``seed``), even frames only (with their original frame
    numbers). Queries are at odd frames of (a) the same performances ("held_out") and (b) another body's
    performances (variation ``seed + 1``, "other_body"). Returns ``(library motions, {scenario: query motions})``."""
    rng = np.random.default_rng(seed)
    teach = performances(REFERENCE_BODY, seed)
    lib = [(Motion3D(m.xyz[::2], m.joint_names, m.fps, m.name), np.arange(0, m.n_frames, 2)) for m in teach]
    return lib, {"held_out": teach, "other_body": performances(query_body(rng), seed + 1)}


def frame_hit(motion: Motion3D, k: int, chosen: int) -> tuple[bool, bool]:
    """``(strict, pose)``: the chosen frame is within +-1 of ``k``; or its pose (in the query's own performance) is
    no farther from frame k's than frame k's neighbours are (a static phase or a pose the motion revisits)."""
    if abs(chosen - k) <= 1:
        return True, True
    if not 0 <= chosen < motion.n_frames:
        return False, False
    d = lambda a: np.linalg.norm(motion.xyz[a] - motion.xyz[k], axis=-1).mean()  # noqa: E731
    step = max(d(j) for j in (k - 1, k + 1) if 0 <= j < motion.n_frames)
    return False, bool(d(chosen) <= step)

"""Synthetic 2D observations: detector-like joint tracks for a rig, and user clicks in a broadcast frame.

Pixels follow OpenCV (the centre of the top-left pixel is (0, 0)); a point is inside an image of size (w, h)
when ``-0.5 <= x < w - 0.5`` and ``-0.5 <= y < h - 0.5``.
"""

from __future__ import annotations

import numpy as np

from capture.cameras.group import CameraGroup
from capture.keypoints.tracks2d import Tracks2D
from triangulate.motion import Motion3D

# Detector-like confidences: clean points around 0.85, gross outliers around 0.7; the ranges overlap, so a
# score alone does not give an outlier away. Every observed point scores at least _MIN_SCORE.
_CLEAN_SCORE, _OUTLIER_SCORE, _SCORE_STD, _MIN_SCORE = 0.85, 0.7, 0.1, 0.05


def inside_image(cameras: CameraGroup, xy: np.ndarray) -> np.ndarray:
    """``(C, ...)`` True where the pixels ``xy (C, ..., 2)`` are finite and inside each camera's image."""
    wh = cameras.image_wh.reshape((len(cameras),) + (1,) * (xy.ndim - 2) + (2,))
    with np.errstate(invalid="ignore"):
        return np.all((xy >= -0.5) & (xy < wh - 0.5), axis=-1)


def _check_rate(name: str, value: float) -> float:
    value = float(value)
    if not (0.0 <= value <= 1.0):
        raise ValueError(f"{name}: expected a fraction in [0, 1], got {value}")
    return value


def observe(cameras: CameraGroup, motion: Motion3D, noise_px: float = 1.0, dropout: float = 0.0,
            outlier_rate: float = 0.0, outlier_px=(30.0, 200.0), seed: int = 0) -> Tracks2D:
    """What a keypoint detector would report for ``motion`` filmed by ``cameras``.

    Every joint is projected (with distortion), then: isotropic Gaussian noise of std ``noise_px`` per
    coordinate; each observation is dropped with probability ``dropout``; each remaining one is replaced with
    probability ``outlier_rate`` by a gross outlier, displaced from the truth by a uniform distance in
    ``outlier_px`` in a uniform direction (then clamped into the image). Points behind a camera, outside its
    image or NaN in ``motion`` are misses. Misses and drops are NaN with score 0.

    Args:
        cameras: C cameras.
        motion: F frames of J joints, metres.
        noise_px: std of the noise per coordinate, pixels.
        dropout: fraction of observations dropped, in [0, 1].
        outlier_rate: fraction of the kept observations that are gross outliers, in [0, 1].
        outlier_px: ``(min, max)`` displacement of an outlier, pixels.
        seed: seed of every draw.

    Returns:
        :class:`~capture.keypoints.tracks2d.Tracks2D` with ``xy (C, F, J, 2)`` and scores in [0.05, 1] where observed.
    """
    if not (np.isfinite(noise_px) and noise_px >= 0):
        raise ValueError(f"noise_px: expected a non-negative std in pixels, got {noise_px}")
    dropout, outlier_rate = _check_rate("dropout", dropout), _check_rate("outlier_rate", outlier_rate)
    lo, hi = (float(v) for v in outlier_px)
    if not (0 <= lo <= hi):
        raise ValueError(f"outlier_px: expected (min, max) with 0 <= min <= max, got {tuple(outlier_px)}")
    rng = np.random.default_rng(seed)
    truth = cameras.project(motion.xyz)
    shape = truth.shape[:-1]
    xy = truth + rng.normal(0.0, noise_px, truth.shape)
    dropped = rng.random(shape) < dropout
    outlier = (rng.random(shape) < outlier_rate) & ~dropped
    angle, radius = rng.uniform(0, 2 * np.pi, shape), rng.uniform(lo, hi, shape)
    jump = radius[..., None] * np.stack([np.cos(angle), np.sin(angle)], axis=-1)
    wh = cameras.image_wh.reshape((len(cameras), 1, 1, 2))
    xy = np.where(outlier[..., None], np.clip(truth + jump, -0.5, wh - 0.5 - 1e-6), xy)
    score = np.clip(np.where(outlier, _OUTLIER_SCORE, _CLEAN_SCORE) + rng.normal(0, _SCORE_STD, shape),
                    _MIN_SCORE, 1.0)
    seen = inside_image(cameras, truth) & inside_image(cameras, xy) & ~dropped
    xy[~seen] = np.nan
    score[~seen] = 0.0
    return Tracks2D(xy, score, motion.joint_names, cameras.names, motion.fps)


def click(camera: CameraGroup, xyz: np.ndarray, joint_names, joints, noise_px: float = 2.0,
          seed: int = 0) -> dict[str, tuple[float, float]]:
    """Noisy 2D clicks of the named joints of one 3D pose, as a user would place them in one camera's image.

    Args:
        camera: a one-camera :class:`~capture.cameras.group.CameraGroup`.
        xyz: ``(J, 3)`` the pose, metres.
        joint_names: ``(J,)`` names of the rows of ``xyz``.
        joints: names of the joints to click, e.g. :data:`base.joints.LIMB_JOINTS`.
        noise_px: std of the click noise per coordinate, pixels.
        seed: seed of the noise.

    Returns:
        ``{joint: (x, y)}`` pixels, in the order of ``joints``.

    Raises:
        ValueError: more than one camera, an unknown joint name, or a joint that is behind the camera, outside
            its image or NaN (it could not be clicked).
    """
    if len(camera) != 1:
        raise ValueError(f"click: expected a CameraGroup of one camera, got {len(camera)}: {list(camera.names)}")
    names = tuple(joint_names)
    xyz = np.asarray(xyz, dtype=float)
    if xyz.shape != (len(names), 3):
        raise ValueError(f"click: xyz must be ({len(names)}, 3) to match joint_names, got {xyz.shape}")
    unknown = [j for j in joints if j not in names]
    if unknown:
        raise ValueError(f"click: unknown joints {unknown}; joints are {list(names)}")
    idx = [names.index(j) for j in joints]
    truth = camera.project(xyz[idx])
    hidden = [j for j, ok in zip(joints, inside_image(camera, truth)[0]) if not ok]
    if hidden:
        raise ValueError(f"click: joints {hidden} are behind camera {camera.names[0]!r} or outside its image")
    xy = truth[0] + np.random.default_rng(seed).normal(0.0, noise_px, truth[0].shape)
    return {j: (float(x), float(y)) for j, (x, y) in zip(joints, xy)}

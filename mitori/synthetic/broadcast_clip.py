"""A synthetic broadcast clip: frames of a motion rendered by a known camera over a playing field, with the true
2D joint pixels, for the clicking page's tests, its benchmark and screenshots.

The body is drawn as a figure of thick limbs (far limbs first, so near ones cover them), a head and a torso, over a
striped field with lines and seeded sensor noise. Pixels follow OpenCV: the centre of the top-left pixel is (0, 0);
lines are drawn with 4 bits of sub-pixel precision, so a joint's true pixel is where the limbs meet.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from base.joints import COCO17
from capture.cameras.group import CameraGroup
from mitori.synthetic.camera_rigs import broadcast_camera
from triangulate.motion import Motion3D

_SHIFT = 4                                   # cv2 drawing: coordinates in 1/16 pixel
_LIMB_WIDTH_M = 0.11                         # a limb's drawn thickness, metres
_HEAD_RADIUS_M = 0.11
_BONES = (("left_shoulder", "left_elbow"), ("left_elbow", "left_wrist"), ("right_shoulder", "right_elbow"),
          ("right_elbow", "right_wrist"), ("left_hip", "left_knee"), ("left_knee", "left_ankle"),
          ("right_hip", "right_knee"), ("right_knee", "right_ankle"))
_SHIRT, _TROUSERS, _SKIN = (235, 235, 240), (70, 60, 55), (120, 150, 200)   # BGR


@dataclass(frozen=True, eq=False)
class BroadcastClip:
    """Rendered frames and their truth.

    Attributes:
        images: ``(F, H, W, 3)`` uint8 BGR frames.
        frames: ``(F,)`` the motion frame each image shows.
        joints_xy: ``(F, J, 2)`` true pixels of every joint of ``joint_names``.
        joint_names: ``(J,)`` the motion's joint names.
        camera: the one-camera group the clip was rendered with.
        motion: the motion rendered.
    """

    images: np.ndarray
    frames: np.ndarray
    joints_xy: np.ndarray
    joint_names: tuple[str, ...]
    camera: CameraGroup
    motion: Motion3D

    def pixel(self, k: int, joint: str) -> np.ndarray:
        """``(2,)`` true pixel of ``joint`` in image ``k``."""
        return self.joints_xy[k, self.joint_names.index(joint)]


def _field(w: int, h: int, rng: np.random.Generator) -> np.ndarray:
    """A mown grass field with two white lines, BGR."""
    x = np.arange(w)
    stripes = ((x // 120) % 2).astype(float)[None, :, None]
    base = np.array([60, 130, 70], float) + 14 * stripes + rng.normal(0, 3, (h, 1, 1))
    image = np.broadcast_to(base, (h, w, 3)).astype(np.uint8).copy()
    cv2.line(image, (0, int(0.78 * h)), (w, int(0.70 * h)), (230, 230, 230), 5, cv2.LINE_AA)
    cv2.line(image, (int(0.15 * w), h), (int(0.35 * w), 0), (230, 230, 230), 4, cv2.LINE_AA)
    return image


def _fixed(p) -> tuple[int, int]:
    """Pixel (OpenCV convention) -> cv2's fixed-point drawing coordinates."""
    return int(round(p[0] * (1 << _SHIFT))), int(round(p[1] * (1 << _SHIFT)))


def _draw_body(image: np.ndarray, xy: dict, depth: dict, px_per_m: float) -> None:
    """Draw torso, limbs (far first) and head of one pose given pixels ``xy`` and camera depths ``depth``."""
    width = max(2, int(round(_LIMB_WIDTH_M * px_per_m)))
    torso = np.array([xy[j] for j in ("left_shoulder", "right_shoulder", "right_hip", "left_hip")])
    cv2.fillConvexPoly(image, np.array([_fixed(p) for p in torso], np.int32), _SHIRT, cv2.LINE_AA, _SHIFT)
    for a, b in sorted(_BONES, key=lambda bone: -(depth[bone[0]] + depth[bone[1]])):
        colour = _TROUSERS if "hip" in a or "knee" in a else _SHIRT if "shoulder" in a else _SKIN
        cv2.line(image, _fixed(xy[a]), _fixed(xy[b]), colour, width, cv2.LINE_AA, _SHIFT)
    head = (np.asarray(xy["left_ear"]) + np.asarray(xy["right_ear"])) / 2
    cv2.circle(image, _fixed(head), int(round(_HEAD_RADIUS_M * px_per_m * (1 << _SHIFT))), _SKIN, -1,
               cv2.LINE_AA, _SHIFT)


def render_broadcast_clip(motion: Motion3D, frames, camera: CameraGroup | None = None, noise: float = 2.0,
                          seed: int = 0) -> BroadcastClip:
    """Render ``frames`` of ``motion`` as the broadcast ``camera`` sees them.

    Args:
        motion: a COCO-17 motion, metres.
        frames: ``(F,)`` frame indices of ``motion``.
        camera: one camera (default :func:`broadcast_camera` with the body ~300 px tall, a far view).
        noise: std of the sensor noise added to every pixel, grey levels.
        seed: seeds the field and the noise.

    Returns:
        The :class:`BroadcastClip`.

    Raises:
        ValueError: a joint falls behind the camera or outside the image.
    """
    if tuple(motion.joint_names) != COCO17:
        raise ValueError(f"render_broadcast_clip: expected COCO-17 joints, got {list(motion.joint_names)}")
    camera = camera or broadcast_camera(body_height_px=300.0)
    frames = np.asarray(frames, dtype=int)
    rng = np.random.default_rng(seed)
    w, h = (int(v) for v in camera.image_wh[0])
    field = _field(w, h, rng)
    xyz = motion.xyz[frames]
    xy = camera.project(xyz)[0]
    if not (np.isfinite(xy).all() and (xy >= -0.5).all() and (xy < [w - 0.5, h - 0.5]).all()):
        raise ValueError("render_broadcast_clip: a joint is behind the camera or outside the image")
    depth = camera.to_camera(xyz)[0, ..., 2]
    focal = float(camera.K[0, 0, 0])
    images = np.empty((len(frames), h, w, 3), np.uint8)
    for k in range(len(frames)):
        image = field.copy()
        named = dict(zip(motion.joint_names, xy[k]))
        _draw_body(image, named, dict(zip(motion.joint_names, depth[k])), focal / float(depth[k].mean()))
        images[k] = np.clip(image + rng.normal(0, noise, image.shape), 0, 255).astype(np.uint8)
    return BroadcastClip(images, frames, xy, tuple(motion.joint_names), camera, motion)

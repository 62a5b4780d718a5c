"""Synthetic cameras: a calibrated capture ring around the batter and a far telephoto broadcast camera.

World frame: z up, floor z = 0, metres (the batter near the origin, the pitcher along +x; see
:mod:`mitori.synthetic.swing`). Cameras follow OpenCV: x right, y down, z forward (the optical axis).
"""

from __future__ import annotations

import numpy as np

from capture.cameras.group import CameraGroup

#: Stature the broadcast focal length is chosen for, metres.
BROADCAST_STATURE_M = 1.75

# Ring jitter: uniform ranges (±) of each perturbation, so tests can bound the result.
_JITTER = {
    "radius_m": 0.15, "height_m": 0.15, "azimuth_deg": 3.0, "target_m": 0.10, "roll_deg": 2.0,
    "focal_rel": 0.05, "aspect_rel": 0.002, "principal_px": 20.0,
    "k1": 0.03, "p_tangential": 1e-3, "k3": 0.02,
}
_K2_RANGE = (0.0, 0.08)  # sports-camera zooms at the wide end: mild barrel k1 < 0, small positive k2


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """``cam_from_world (3, 4)`` of a camera at ``eye (3,)`` looking at ``target (3,)``, metres.

    OpenCV axes: z from the eye toward the target, x to the right, y down (image "up" is along ``up``).

    Raises:
        ValueError: ``eye`` equals ``target``, or the viewing direction is parallel to ``up``.
    """
    eye, target, up = (np.asarray(v, dtype=float).reshape(3) for v in (eye, target, up))
    forward = target - eye
    if np.linalg.norm(forward) < 1e-12:
        raise ValueError(f"look_at: eye and target coincide at {eye.tolist()}")
    z = forward / np.linalg.norm(forward)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9 * np.linalg.norm(up):
        raise ValueError(f"look_at: viewing direction {z.tolist()} is parallel to up {up.tolist()}; pass another up")
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z])
    return np.concatenate([R, (-R @ eye)[:, None]], axis=1)


def _roll(cam_from_world: np.ndarray, roll: float) -> np.ndarray:
    """Turn a camera about its own optical axis by ``roll`` radians."""
    c, s = np.cos(roll), np.sin(roll)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return Rz @ cam_from_world


def _intrinsics(focal_px: float, image_wh, k1: float, rng: np.random.Generator | None):
    """``K (3, 3)`` and ``dist (5,)``; jittered within ``_JITTER`` when ``rng`` is given."""
    w, h = image_wh
    centre = np.array([(w - 1) / 2, (h - 1) / 2])  # OpenCV: the top-left pixel's centre is (0, 0)
    if rng is None:
        fx = fy = focal_px
        dist = [k1, 0.0, 0.0, 0.0, 0.0]
    else:
        def draw(key, size=None):
            return rng.uniform(-_JITTER[key], _JITTER[key], size)

        fx = focal_px * (1 + draw("focal_rel"))
        fy = fx * (1 + draw("aspect_rel"))
        centre = centre + draw("principal_px", 2)
        p1, p2 = draw("p_tangential", 2)
        dist = [k1 + draw("k1"), rng.uniform(*_K2_RANGE), p1, p2, draw("k3")]
    return np.array([[fx, 0, centre[0]], [0, fy, centre[1]], [0, 0, 1]]), np.array(dist)


def ring_rig(n_cameras: int = 6, radius_m: float = 4.5, height_m: float = 1.6, target=(0.0, 0.0, 1.0),
             image_wh=(1920, 1080), focal_px: float = 1400.0, k1: float = -0.12, seed: int = 0,
             jitter: bool = True) -> CameraGroup:
    """Cameras evenly spaced on a horizontal ring, all looking at ``target``.

    Camera ``i`` sits at azimuth ``360° i / n_cameras`` (counter-clockwise from +x, so ``cam_0`` is on the
    pitcher's side) at ``radius_m`` from the z axis and ``height_m`` above the floor. With ``jitter`` each
    camera's radius, height and azimuth, aim point, roll, focal length, aspect, principal point and
    distortion ``(k1, k2, p1, p2, k3)`` get seeded uniform perturbations (ranges in ``_JITTER``: radius and
    height ±0.15 m, azimuth ±3°, focal ±5 %, principal point ±20 px, k1 ±0.03, k2 in [0, 0.08]).

    Args:
        n_cameras: number of cameras (designed for 4 to 8; at least 2).
        radius_m, height_m: ring radius and camera height, metres.
        target: ``(3,)`` point every camera looks at, metres.
        image_wh: image width and height, pixels.
        focal_px: focal length, pixels.
        k1: radial distortion of every camera (before jitter).
        seed: seed of the jitter.
        jitter: perturb the cameras; without it the ring is exact and ``dist = (k1, 0, 0, 0, 0)``.

    Returns:
        A :class:`~capture.cameras.group.CameraGroup` named ``cam_0 .. cam_{C-1}``.
    """
    if int(n_cameras) != n_cameras or n_cameras < 2:
        raise ValueError(f"n_cameras: expected an integer of at least 2, got {n_cameras}")
    if not (radius_m > 0 and focal_px > 0):
        raise ValueError(f"radius_m and focal_px must be positive, got {radius_m} and {focal_px}")
    n = int(n_cameras)
    rng = np.random.default_rng(seed) if jitter else None
    pose_jitter = _pose_jitter(rng, n)
    azimuth = 2 * np.pi * np.arange(n) / n + np.deg2rad(pose_jitter["azimuth_deg"])
    r, z = radius_m + pose_jitter["radius_m"], height_m + pose_jitter["height_m"]
    eyes = np.stack([r * np.cos(azimuth), r * np.sin(azimuth), z], axis=1)
    aims = np.asarray(target, dtype=float) + pose_jitter["target_m"]
    poses = [_roll(look_at(e, a), np.deg2rad(roll)) for e, a, roll in zip(eyes, aims, pose_jitter["roll_deg"])]
    K, dist = zip(*(_intrinsics(focal_px, image_wh, k1, rng) for _ in range(n)))
    return CameraGroup(tuple(f"cam_{i}" for i in range(n)), np.array(K), np.array(dist), np.array(poses),
                       np.tile(np.asarray(image_wh, dtype=float), (n, 1)))


def _pose_jitter(rng: np.random.Generator | None, n: int) -> dict[str, np.ndarray]:
    """Per-camera placement perturbations, uniform within ``_JITTER``; zeros when ``rng`` is None."""
    sizes = {"azimuth_deg": (n,), "radius_m": (n,), "height_m": (n,), "roll_deg": (n,), "target_m": (n, 3)}
    if rng is None:
        return {key: np.zeros(size) for key, size in sizes.items()}
    return {key: rng.uniform(-_JITTER[key], _JITTER[key], size) for key, size in sizes.items()}


def broadcast_camera(azimuth_deg: float = -10.0, elevation_deg: float = 6.0, distance_m: float = 100.0,
                     body_height_px: float = 500.0, image_wh=(1920, 1080), target=(0.0, 0.0, 1.0),
                     name: str = "broadcast") -> CameraGroup:
    """A far, telephoto, distortion-free camera looking at ``target``; not part of any rig.

    The default is a centre-field view: 100 m behind the pitcher (+x), 10° round toward the side the batter
    faces (so the chest is partly visible), 6° above the target (about 11.5 m up). The focal length makes a
    :data:`BROADCAST_STATURE_M` person at the target about ``body_height_px`` tall
    (``f = body_height_px * distance_m / 1.75``; 28 571 px by default, a 1920 px image then spans ~6.7 m).

    Args:
        azimuth_deg: direction from the target to the camera, counter-clockwise from +x, degrees.
        elevation_deg: angle of the camera above the target's horizontal plane, degrees.
        distance_m: camera to target, metres.
        body_height_px: projected height of a 1.75 m person at the target, pixels.
        image_wh: image width and height, pixels.
        target: ``(3,)`` the aim point, metres; it projects to the image centre.
        name: the camera's name.

    Returns:
        A one-camera :class:`~capture.cameras.group.CameraGroup`.
    """
    if not (distance_m > 0 and body_height_px > 0):
        raise ValueError(f"distance_m and body_height_px must be positive, got {distance_m} and {body_height_px}")
    az, el = np.deg2rad(azimuth_deg), np.deg2rad(elevation_deg)
    target = np.asarray(target, dtype=float)
    eye = target + distance_m * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    f = body_height_px * distance_m / BROADCAST_STATURE_M
    w, h = image_wh
    K = np.array([[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1]])
    return CameraGroup((name,), K[None], np.zeros((1, 5)), look_at(eye, target)[None],
                       np.asarray(image_wh, dtype=float)[None])

"""Pose algebra on ``b_from_a (..., 3, 4)`` rigid transforms, metres: a point X maps to ``R @ X + t``.

Names read right to left: ``compose(a_from_b, b_from_c)`` is ``a_from_c``. Rotations are proper 3x3 matrices;
rotation vectors (axis times angle, radians) go through :class:`scipy.spatial.transform.Rotation`, or
:func:`rotation_matrices` (scipy's own operations, for hot loops).
"""

from __future__ import annotations

import numpy as np


def compose(a_from_b: np.ndarray, b_from_c: np.ndarray) -> np.ndarray:
    """``a_from_c`` from ``a_from_b`` and ``b_from_c``, ``(..., 3, 4)`` poses (broadcast)."""
    R = a_from_b[..., :3] @ b_from_c[..., :3]
    t = (a_from_b[..., :3] @ b_from_c[..., 3:])[..., 0] + a_from_b[..., 3]
    return np.concatenate([R, t[..., None]], axis=-1)


def invert(a_from_b: np.ndarray) -> np.ndarray:
    """``b_from_a`` of ``(..., 3, 4)`` poses."""
    Rt = np.swapaxes(a_from_b[..., :3], -1, -2)
    return np.concatenate([Rt, -(Rt @ a_from_b[..., 3:])], axis=-1)


def centers(cam_from_world: np.ndarray) -> np.ndarray:
    """``(..., 3, 4)`` poses -> ``(..., 3)`` the origin of each camera frame in world coordinates, ``-R^T t``."""
    return -np.einsum("...ji,...j->...i", cam_from_world[..., :3], cam_from_world[..., 3])


def rotation_angle_deg(Ra: np.ndarray, Rb: np.ndarray) -> np.ndarray:
    """The angle of the rotation between ``Ra (..., 3, 3)`` and ``Rb (..., 3, 3)``, degrees (broadcast)."""
    cos = (np.einsum("...ij,...ij->...", np.asarray(Ra, float), np.asarray(Rb, float)) - 1) / 2
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def from_rotvec(rotvec: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``(n, 3)`` rotation vectors (rad) and ``(n, 3)`` translations -> ``(n, 3, 4)`` poses."""
    from scipy.spatial.transform import Rotation

    return np.concatenate([Rotation.from_rotvec(rotvec).as_matrix(), np.asarray(t)[..., None]], axis=-1)


def rotation_matrices(phi: np.ndarray) -> np.ndarray:
    """``(..., 3)`` rotation vectors, rad -> ``(..., 3, 3)`` matrices by the unit quaternion
    ``(sin(|phi| / 2) phi / |phi|, cos(|phi| / 2))``, the same operations as scipy's ``Rotation.from_rotvec(phi)
    .as_matrix()`` (bit-identical there, measured over 7 x 10^5 vectors of 1e-6..3 rad) without its per-call
    object construction (~0.1 ms; the matcher's Lowe fit calls it ~13 times per query)."""
    angle = np.sqrt((phi ** 2).sum(-1))
    small = angle <= 1e-3                                                # scipy's Taylor branch
    a2 = angle ** 2
    scale = np.where(small, 0.5 - a2 / 48 + a2 ** 2 / 3840, np.sin(angle / 2) / (angle + small))
    q = phi * scale[..., None]
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], np.cos(angle / 2)
    x2, y2, z2, w2 = x * x, y * y, z * z, w * w
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    return np.stack([x2 - y2 - z2 + w2, 2 * (xy - zw), 2 * (xz + yw), 2 * (xy + zw), -x2 + y2 - z2 + w2,
                     2 * (yz - xw), 2 * (xz - yw), 2 * (yz + xw), -x2 - y2 + z2 + w2], -1).reshape(phi.shape + (3,))


def to_rotvec(poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(n, 3, 4)`` poses -> ``(n, 3)`` rotation vectors (rad) and ``(n, 3)`` translations."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(poses[..., :3]).as_rotvec(), poses[..., 3]


def skew(v: np.ndarray) -> np.ndarray:
    """``(..., 3)`` -> ``(..., 3, 3)`` cross-product matrices, ``skew(v) @ w = v x w``."""
    z = np.zeros_like(v[..., 0])
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([np.stack([z, -w, y], -1), np.stack([w, z, -x], -1), np.stack([-y, x, z], -1)], -2)

"""A rig from people alone: camera poses from the subject's 2D joints, with known intrinsics and no board.

1. Each camera pair's relative pose from the joints both see: the essential matrix by RANSAC
   (``cv2.findEssentialMat`` on undistorted normalised points) and ``cv2.recoverPose``; the pair's weight is its
   inlier count.
2. The cameras are chained over the best-connected spanning tree of that graph (maximum total inliers, from the
   camera with the most): a pair's translation has no scale of its own, so each new camera's baseline is scaled
   so that the joints triangulated by its pair agree in depth (median ratio) with those already triangulated.
3. The chained rig is refined by :func:`triangulate.selfcal.refine_rig` (bundle adjustment, 3D joints free).
4. Metric scale from the subject's height: the median limb and trunk lengths over the clip, each divided by
   its share of stature (Drillis & Contini 1966, as in Winter's "Biomechanics and Motor Control of Human
   Movement", fig. 4.1), give a stature; their median is scaled to ``subject_height_m``.
5. World frame: z up along the body axis of the most upright frames (ankles to shoulders), the floor at z = 0
   under the feet (heels and big toes where the layout has them, else the ankles less their height above the
   floor), the origin under the subject's mean ankle position, x toward the first camera.

The scale and the floor are only as good as the anthropometric ratios: a subject with long legs for their
height comes out a few per cent off; the camera rotations do not depend on them.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from pydantic import Field

from base.config import StageConfig
from base.errors import InputError, ShapeError
from base.poses import compose
from capture.cameras.group import CameraGroup
from triangulate.config import PLAIN_DLT
from triangulate.points import triangulate
from triangulate.selfcal import SelfCalConfig, SelfCalResult, refine_rig

log = logging.getLogger(__name__)

#: Segment -> (proximal, distal, share of stature). The trunk runs from the hip centre to the shoulder centre.
STATURE_SHARES = {
    "shank": ("knee", "ankle", 0.246), "thigh": ("hip", "knee", 0.245), "upper_arm": ("shoulder", "elbow", 0.186),
    "forearm": ("elbow", "wrist", 0.146), "trunk": ("hip", "shoulder", 0.288),
}
ANKLE_HEIGHT = 0.039  # floor -> ankle joint, share of stature (same source)


class PeopleRigConfig(StageConfig):
    """How a rig is built from people alone (``mitori calibrate people``)."""

    pair_score_gate: float = Field(0.5, ge=0.0, le=1.0, description="joints with a lower confidence are not "
                                   "used for the essential matrices")
    ransac_px: float = Field(4.0, gt=0.0, description="RANSAC inlier threshold of the essential matrix (px)")
    min_pair_inliers: int = Field(30, ge=8, description="fewest inliers for a camera pair to be an edge")
    upright_share: float = Field(0.2, gt=0.0, le=1.0, description="share of frames, the most upright, that "
                                 "define the up direction")


@dataclass(frozen=True, eq=False)
class PeopleRig:
    """A rig built from people.

    Attributes:
        cameras: the rig, metres, floor at z = 0, z up.
        edges: the spanning tree's camera pairs, ``(parent, child, inliers)`` by index, in the order chained.
        stature_m: the subject's stature as the chained rig measured it, before scaling (its own units).
        refinement: the bundle adjustment's report (its errors are in the chained rig's units, its changes too).
    """

    cameras: CameraGroup
    edges: tuple[tuple[int, int, int], ...]
    stature_m: float
    refinement: SelfCalResult


def _side_pairs(names, segment: str):
    a, b, share = STATURE_SHARES[segment]
    if segment == "trunk":
        return [((f"left_{a}", f"right_{a}"), (f"left_{b}", f"right_{b}"), share)]
    return [((f"{side}_{a}",), (f"{side}_{b}",), share) for side in ("left", "right")]


def _centre(xyz: np.ndarray, names, joints) -> np.ndarray:
    return np.mean([xyz[:, names.index(j)] for j in joints], axis=0)


def estimate_stature(xyz: np.ndarray, joint_names) -> float:
    """The subject's stature from its segment lengths: the median over segments of (median length over the
    frames / the segment's share of stature), in the units of ``xyz (F, J, 3)``; NaN if no segment is seen."""
    names = list(joint_names)
    estimates = []
    for segment in STATURE_SHARES:
        for prox, dist, share in _side_pairs(names, segment):
            if all(j in names for j in prox + dist):
                length = np.linalg.norm(_centre(xyz, names, prox) - _centre(xyz, names, dist), axis=-1)
                if np.isfinite(length).sum() >= 3:
                    estimates.append(np.nanmedian(length) / share)
    return float(np.median(estimates)) if estimates else float("nan")


def _pair_pose(norm: np.ndarray, ok: np.ndarray, a: int, b: int, threshold: float):
    """``(b_from_a (3, 4) unit baseline, inliers)`` from the joints both cameras see, or None."""
    import cv2

    both = ok[a] & ok[b]
    if both.sum() < 8:
        return None, 0
    pa, pb = norm[a][both].reshape(-1, 2), norm[b][both].reshape(-1, 2)
    E, mask = cv2.findEssentialMat(pa, pb, np.eye(3), method=cv2.RANSAC, prob=0.999, threshold=threshold)
    if E is None or E.shape != (3, 3):
        return None, 0
    n, R, t, mask = cv2.recoverPose(E, pa, pb, np.eye(3), mask=mask)
    return np.concatenate([R, t.reshape(3, 1)], 1), int(n)


def _spanning_tree(weights: np.ndarray, minimum: int, names) -> list[tuple[int, int]]:
    """Prim's maximum spanning tree from the best-connected camera; InputError if the graph is not connected."""
    C = len(weights)
    usable = np.where(weights >= minimum, weights, 0)
    placed, edges = [int(np.argmax(usable.sum(1)))], []
    while len(placed) < C:
        rest = [c for c in range(C) if c not in placed]
        sub = usable[np.ix_(placed, rest)]
        if sub.max() <= 0:
            raise InputError(f"cameras {[names[c] for c in rest]} share too few joints with the others for an "
                             f"essential matrix (fewer than {minimum} inliers with every placed camera)")
        i, j = np.unravel_index(np.argmax(sub), sub.shape)
        edges.append((placed[i], rest[j]))
        placed.append(rest[j])
    return edges


def chain_rig(intrinsics: CameraGroup, xy: np.ndarray, score: np.ndarray, conf: PeopleRigConfig):
    """Chained initial poses (world = the root camera's frame, arbitrary scale) and the tree's edges."""
    C = len(intrinsics)
    ok = np.isfinite(xy).all(-1) & (score >= conf.pair_score_gate)
    norm = intrinsics.undistort(np.where(ok[..., None], xy, 0.0))
    threshold = conf.ransac_px / float(np.mean(intrinsics.K[:, [0, 1], [0, 1]]))
    rel, inliers = {}, np.zeros((C, C), int)
    for a in range(C):
        for b in range(a + 1, C):
            pose, n = _pair_pose(norm, ok, a, b, threshold)
            if pose is not None:
                rel[a, b], inliers[a, b], inliers[b, a] = pose, n, n
    tree = _spanning_tree(inliers, conf.min_pair_inliers, intrinsics.names)
    poses = np.zeros((C, 3, 4))
    poses[tree[0][0]] = np.eye(3, 4)
    placed = [tree[0][0]]
    for parent, child in tree:
        b_from_a = rel[min(parent, child), max(parent, child)]
        child_from_parent = b_from_a if parent < child else _inverse(b_from_a)
        scale = 1.0 if len(placed) == 1 else _edge_scale(intrinsics, xy, ok, poses, placed, parent, child,
                                                         child_from_parent)
        step = child_from_parent.copy()
        step[:, 3] *= scale
        poses[child] = compose(step, poses[parent])
        placed.append(child)
    edges = tuple((p, c, int(inliers[p, c])) for p, c in tree)
    return CameraGroup(intrinsics.names, intrinsics.K, intrinsics.dist, poses, intrinsics.image_wh,
                       intrinsics.fisheye), edges


def _inverse(pose: np.ndarray) -> np.ndarray:
    R = pose[:, :3].T
    return np.concatenate([R, -(R @ pose[:, 3:])], 1)


def _edge_scale(intrinsics, xy, ok, poses, placed, parent, child, child_from_parent) -> float:
    """The baseline length of a new pair that makes its joints' depths in the parent camera agree with the
    joints triangulated by the cameras already placed (median ratio)."""
    def depths(group_idx, group_poses):
        group = CameraGroup(tuple(intrinsics.names[i] for i in group_idx), intrinsics.K[group_idx],
                            intrinsics.dist[group_idx], group_poses, intrinsics.image_wh[group_idx],
                            intrinsics.fisheye)
        pts = triangulate(group, np.where(ok[group_idx, ..., None], xy[group_idx], np.nan),
                          ok[group_idx].astype(float), PLAIN_DLT)
        return pts

    placed_pts = depths(placed, poses[placed])
    z_placed = (placed_pts @ poses[parent, :, :3].T + poses[parent, :, 3])[..., 2]
    pair_pts = depths([parent, child], np.stack([np.eye(3, 4), child_from_parent]))
    ratio = z_placed / pair_pts[..., 2]
    ratio = ratio[np.isfinite(ratio) & (ratio > 0)]
    if ratio.size < 8:
        raise InputError(f"cameras {intrinsics.names[parent]} and {intrinsics.names[child]}: too few joints seen "
                         "by them and the cameras already placed to carry the scale along the chain")
    return float(np.median(ratio))


def _world_frame(xyz: np.ndarray, names, cameras: CameraGroup, stature: float, conf: PeopleRigConfig):
    """``(R (3, 3), origin (3,))``: rows of R are the world axes in the chained frame; origin on the floor."""
    names = list(names)
    need = ["left_ankle", "right_ankle", "left_shoulder", "right_shoulder"]
    missing = [j for j in need if j not in names]
    if missing:
        raise InputError(f"the keypoints lack {missing}, needed for the floor and the up direction")
    axis = _centre(xyz, names, need[2:]) - _centre(xyz, names, need[:2])
    length = np.linalg.norm(axis, axis=-1)
    good = np.isfinite(length)
    tall = good & (length >= np.quantile(length[good], 1 - conf.upright_share))
    up = np.median(axis[tall] / length[tall, None], axis=0)
    up /= np.linalg.norm(up)
    feet = [j for j in ("left_heel", "right_heel", "left_big_toe", "right_big_toe") if j in names]
    if feet:
        heights, offset = np.concatenate([xyz[:, names.index(j)] @ up for j in feet]), 0.0
    else:
        heights, offset = np.concatenate([xyz[:, names.index(j)] @ up for j in need[:2]]), ANKLE_HEIGHT * stature
    floor = np.nanpercentile(heights, 10) - offset
    ankles = np.nanmean(_centre(xyz, names, need[:2]), axis=0)
    origin = ankles - (ankles @ up - floor) * up
    toward = cameras.centers[0] - origin
    x = toward - (toward @ up) * up
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(up, x), up]), origin


def build_people_rig(intrinsics: CameraGroup, xy: np.ndarray, score: np.ndarray | None, joint_names,
                     subject_height_m: float, conf: PeopleRigConfig | None = None,
                     refine: SelfCalConfig | None = None) -> PeopleRig:
    """Camera poses from the subject's 2D joints (see the module docstring).

    Args:
        intrinsics: the C cameras' intrinsics (their poses are ignored).
        xy: ``(C, F, J, 2)`` pixels, NaN where missing; ``score`` ``(C, F, J)`` confidences (default 1).
        joint_names: ``(J,)`` canonical names (the limbs, shoulders and ankles are needed).
        subject_height_m: the subject's stature, metres.
        conf, refine: the settings of the chain and of the bundle adjustment (defaults: their schemas').

    Returns:
        :class:`PeopleRig`.

    Raises:
        ShapeError: mismatched shapes. InputError: a camera that shares too few joints with the others, missing
        joints, degenerate input (see :func:`triangulate.selfcal.gather`), or a height that is not positive.
    """
    conf, refine = conf or PeopleRigConfig(), refine or SelfCalConfig()
    xy = np.asarray(xy, dtype=float)
    if xy.ndim != 4 or xy.shape[0] != len(intrinsics) or xy.shape[2] != len(joint_names) or xy.shape[-1] != 2:
        raise ShapeError("xy", f"({len(intrinsics)}, F, {len(joint_names)}, 2)", xy.shape)
    score = np.ones(xy.shape[:-1]) if score is None else np.nan_to_num(np.asarray(score, dtype=float))
    if not (np.isfinite(subject_height_m) and subject_height_m > 0):
        raise InputError(f"subject height: expected a positive number of metres, got {subject_height_m}")
    chained, edges = chain_rig(intrinsics, xy, score, conf)
    result = refine_rig(chained, xy, score, refine)
    rig = result.cameras
    gate = score >= refine.score_gate
    xyz = triangulate(rig, np.where(gate[..., None], xy, np.nan), gate.astype(float), PLAIN_DLT)
    stature = estimate_stature(xyz, joint_names)
    if not np.isfinite(stature):
        raise InputError("no limb segment was triangulated in 3+ frames: the subject's height cannot set the scale")
    s = subject_height_m / stature
    axes, origin = _world_frame(xyz, joint_names, rig, stature, conf)
    R = rig.R @ axes.T
    t = s * (np.einsum("cij,j->ci", rig.R, origin) + rig.t)
    poses = np.concatenate([R, t[..., None]], -1)
    log.info("people rig: %s; stature %.4g (chain units) -> %.3f m", result.message, stature, subject_height_m)
    return PeopleRig(CameraGroup(rig.names, rig.K, rig.dist, poses, rig.image_wh, rig.fisheye), edges, stature,
                     result)

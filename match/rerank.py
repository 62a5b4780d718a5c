"""Re-ranking the best candidates with a body that may have another performer's proportions.

The teaching pose is another person's: its limbs are as long as the teaching performer's, and where the clicked
person's are 10 % longer the right frame fits worse than a wrong one that happens to stretch the same way. For the
``[match] rerank`` best rows (and their neighbours) the limb skeleton is therefore refitted with a length scale per
segment (hip width, thigh, shank, trunk, shoulder width, upper arm, forearm; left and right alike) under a prior
(``rerank_sigma_log_length``, about 1 +- 0.08). Every limb joint is the hip centre plus a sum of bone vectors,
``X_j(a) = H + sum_s a_s B_js``, so for a fixed weak-perspective camera the clicks are linear in the scales: they
are solved in closed form, then the camera is refitted to the scaled skeleton (twice), and the row is scored by the
fit on the scaled skeleton plus the prior's cost. Batched over the rows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from base.joints import LIMB_JOINTS
from match.config import MatchConfig
from match.residuals import Targets
from match.viewpoint import ViewpointFit, fit_viewpoint, resolve_camera

SEGMENTS = ("hip_width", "thigh", "shank", "trunk", "shoulder_width", "upper_arm", "forearm")
#: joint -> (the joint its bone hangs off: "H" hip centre, "S" shoulder centre; the bone's segment)
_CHAIN = {"left_hip": ("H", "hip_width"), "right_hip": ("H", "hip_width"),
          "left_knee": ("left_hip", "thigh"), "right_knee": ("right_hip", "thigh"),
          "left_ankle": ("left_knee", "shank"), "right_ankle": ("right_knee", "shank"),
          "left_shoulder": ("S", "shoulder_width"), "right_shoulder": ("S", "shoulder_width"),
          "left_elbow": ("left_shoulder", "upper_arm"), "right_elbow": ("right_shoulder", "upper_arm"),
          "left_wrist": ("left_elbow", "forearm"), "right_wrist": ("right_elbow", "forearm")}


@dataclass(frozen=True, eq=False)
class Reranked:
    """The re-ranked rows of one reading: ``rows (R,)``, their scores (px), the final fit and the segment scales
    ``(R, 7)`` (:data:`SEGMENTS`)."""

    rows: np.ndarray
    scores: np.ndarray
    fit: ViewpointFit
    scales: np.ndarray


def bone_basis(xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(N, 12, 3)`` limb joints (:data:`LIMB_JOINTS` order) -> hip centres ``H (N, 3)`` and ``B (N, 12, 7, 3)``
    with ``X = H + B @ a`` for segment scales ``a (7,)`` (``a = 1`` gives ``xyz`` back)."""
    idx = {j: i for i, j in enumerate(LIMB_JOINTS)}
    H = (xyz[:, idx["left_hip"]] + xyz[:, idx["right_hip"]]) / 2
    S = (xyz[:, idx["left_shoulder"]] + xyz[:, idx["right_shoulder"]]) / 2
    B = np.zeros(xyz.shape[:2] + (len(SEGMENTS), 3))
    trunk = np.zeros((len(xyz), len(SEGMENTS), 3))
    trunk[:, SEGMENTS.index("trunk")] = S - H
    done = {"H": (H, np.zeros_like(trunk)), "S": (S, trunk)}       # position, basis of each joint so far
    for joint in ("left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle",
                  "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist"):
        parent, seg = _CHAIN[joint]
        p_pos, p_basis = done[parent]
        basis = p_basis.copy()
        basis[:, SEGMENTS.index(seg)] += xyz[:, idx[joint]] - p_pos
        done[joint] = (xyz[:, idx[joint]], basis)
        B[:, idx[joint]] = basis
    return H, B


def solve_scales(H, B, R, s, t, xy, w_prior: float) -> np.ndarray:
    """Segment scales ``(N, 7)`` that bring the weak-perspective projections ``s (R X)[:2] + t`` of ``X = H + B a``
    (clicked joints only: ``B (N, K, 7, 3)``) onto ``xy (K, 2)``, with a free image shift and the prior
    ``w_prior |a - 1|``, by linear least squares."""
    n, k = B.shape[:2]
    RB = s[:, None, None, None] * np.einsum("nij,nksj->nksi", R[:, :2], B)            # (N, K, 7, 2)
    M = np.concatenate([RB.transpose(0, 1, 3, 2).reshape(n, 2 * k, len(SEGMENTS)),
                        np.tile(np.eye(2), (k, 1))[None].repeat(n, 0)], axis=2)        # (N, 2K, 9)
    y = (xy[None] - s[:, None, None] * np.einsum("nij,nj->ni", R[:, :2], H)[:, None] - t[:, None]).reshape(n, -1)
    prior = np.concatenate([np.full(len(SEGMENTS), w_prior ** 2), np.zeros(2)])       # on a only, about 1
    A = np.einsum("nri,nrj->nij", M, M) + np.diag(prior)
    g = np.einsum("nri,nr->ni", M, y) + prior
    x = np.linalg.solve(A, g[..., None])[..., 0]
    return np.clip(x[:, :7], 0.5, 2.0)


def rerank_rows(X: np.ndarray, rows: np.ndarray, targets: Targets, conf: MatchConfig,
                focal_px: float | None = None) -> Reranked:
    """Refit library ``rows (R,)``, whose limb joints are ``X (R, 12, 3)`` (:data:`LIMB_JOINTS` order), to
    ``targets`` with segment scales (module doc).

    Returns the rows' scores (``conf.score``'s unit, px; rss includes the prior's cost) and the final fit.
    """
    cols = [LIMB_JOINTS.index(j) for j in targets.joint_names]
    finite = np.isfinite(X).all(axis=(1, 2))
    X = np.where(finite[:, None, None], X, 0.0)
    H, B = bone_basis(X)
    w_prior = conf.fit.sigma_img_px / conf.rerank_sigma_log_length
    weak = conf.fit.model_copy(update={"camera": "weak"})
    a = np.ones((len(rows), len(SEGMENTS)))
    for _ in range(2):
        Xa = H[:, None] + np.einsum("nksj,ns->nkj", B, a)
        fit = fit_viewpoint(Xa[:, cols], targets, weak)
        a = solve_scales(H, B[:, cols], fit.R, fit.scale_px_per_m, fit.t_px, targets.xy, w_prior)
    Xa = H[:, None] + np.einsum("nksj,ns->nkj", B, a)
    fit = fit_viewpoint(Xa[:, cols], targets, resolve_camera(conf.fit, targets.xy, targets.image_wh, focal_px))
    prior = (w_prior * np.log(a)) ** 2
    score = fit.error_px                                   # e_n; rss: the root of the objective plus the prior
    if conf.score == "rss":
        score = np.where(np.isfinite(score), np.sqrt(np.maximum(fit.cost, 0) + prior.sum(1)), np.inf)
    score = np.where(finite, score, np.inf)
    return Reranked(rows, score, fit, a)

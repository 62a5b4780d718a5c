"""Residuals of projected body axes against clicked joints, and their Jacobians.

Two residuals, both in pixels:

- ``line`` (the paper): each clicked part A->B is the line ``X cos(th) + Y sin(th) = d`` (Hesse normal form) and a
  projected endpoint (X_i, Y_i) is off by ``e_i = X_i cos(th) + Y_i sin(th) - d``. The squared distance integrated
  along the projected segment (as a mean over it) is ``(e1^2 + e1 e2 + e2^2) / 3``; its Cholesky factor gives two
  rows ``((e1 + e2/2)/sqrt(3), e2/2)``, so Gauss-Newton minimises exactly that integral.
- ``point`` (ours): projected joint minus clicked joint, 2 rows per clicked joint.
- ``normal_tangential`` (ours): per part, each endpoint's point residual split into its component across the
  clicked part (normal) and along it (tangential, times ``tangential_weight``): 4 rows per part. Clicks are
  usually better across a limb than along it (where exactly is the elbow?), which the weight expresses.

Rows are weighted by sqrt(confidence) (a part's confidence is the lower of its joints'); with the default
confidence 1 this is the unweighted paper objective.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from base.arrays import frozen_array
from base.errors import InputError
from base.joints import LimbPart
from match.config import RESIDUALS, MatchConfig

_SQRT3 = np.sqrt(3.0)

def hesse_line(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The paper's line through clicked points A and B.

    Args:
        a, b: ``(..., 2)`` endpoints (X1, Y1) and (X2, Y2), pixels.

    Returns:
        ``(cos_th, sin_th, d)``, each ``(...)``: ``L = |B - A|``, ``d = (X1 Y2 - X2 Y1) / L``,
        ``cos_th = (Y2 - Y1) / L``, ``sin_th = (X1 - X2) / L``.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    length = np.hypot(b[..., 0] - a[..., 0], b[..., 1] - a[..., 1])
    d = (a[..., 0] * b[..., 1] - b[..., 0] * a[..., 1]) / length
    return (b[..., 1] - a[..., 1]) / length, (a[..., 0] - b[..., 0]) / length, d


def line_distances(ends: np.ndarray, cos_th: np.ndarray, sin_th: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Signed distances ``e_i`` of projected endpoints to their parts' clicked lines.

    Args:
        ends: ``(..., P, 2, 2)`` projected (proximal, distal) endpoints of each part, pixels.
        cos_th, sin_th, d: ``(P,)`` the clicked lines (see :func:`hesse_line`).

    Returns:
        ``(..., P, 2)`` ``e_i = X_i cos_th + Y_i sin_th - d``, pixels.
    """
    return ends[..., 0] * cos_th[:, None] + ends[..., 1] * sin_th[:, None] - d[:, None]


@dataclass(frozen=True, eq=False)
class Targets:
    """What a fit is pulled towards: the clicked joints of the usable parts (both endpoints clicked).

    Attributes:
        kind: one of :data:`RESIDUALS`.
        part_names: ``(P,)`` usable parts.
        joint_names: ``(K,)`` joints the fit uses, in the order model points must be given.
        xy: ``(K, 2)`` their clicked positions, pixels.
        ends: ``(P, 2)`` (proximal, distal) positions of each part's joints in ``joint_names``.
        joint_weight: ``(K,)`` click confidences.
        part_weight: ``(P,)`` lower confidence of each part's two joints; weighs ``e'_k`` in ``e_n``.
        tangential_weight: weight of the along-part component (``normal_tangential`` only), in (0, 1].
        image_wh: ``(2,)`` image size, pixels (the principal point of a perspective fit is its centre), or None.
    """

    kind: str
    part_names: tuple[str, ...]
    joint_names: tuple[str, ...]
    xy: np.ndarray
    ends: np.ndarray
    joint_weight: np.ndarray
    part_weight: np.ndarray
    tangential_weight: float
    image_wh: np.ndarray | None = None
    lines: tuple = field(init=False, repr=False)
    basis: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        if self.kind not in RESIDUALS:
            raise ValueError(f"residual must be one of {RESIDUALS}, got {self.kind!r}")
        k, p = len(self.joint_names), len(self.part_names)
        object.__setattr__(self, "xy", frozen_array(self.xy, "Targets.xy", (k, 2)))
        object.__setattr__(self, "ends", frozen_array(self.ends, "Targets.ends", (p, 2), int))
        object.__setattr__(self, "joint_weight", frozen_array(self.joint_weight, "Targets.joint_weight", (k,)))
        object.__setattr__(self, "part_weight", frozen_array(self.part_weight, "Targets.part_weight", (p,)))
        if not 0 < self.tangential_weight <= 1:
            raise ValueError(f"tangential_weight must be in (0, 1], got {self.tangential_weight}")
        if self.image_wh is not None:
            object.__setattr__(self, "image_wh", frozen_array(self.image_wh, "Targets.image_wh", (2,)))
        a, b = self.xy[self.ends[:, 0]], self.xy[self.ends[:, 1]]
        if self.kind != "point" and np.any(np.hypot(*(b - a).T) < 1e-6):
            bad = [n for n, ab in zip(self.part_names, b - a) if np.hypot(*ab) < 1e-6]
            raise InputError(f"clicks: both joints of {bad} were clicked at the same pixel, so no line is defined")
        object.__setattr__(self, "lines", hesse_line(a, b) if self.kind != "point" else ())
        if self.kind == "normal_tangential":
            cos_th, sin_th, _ = self.lines                             # the normal; the direction is (-sin, cos)
            basis = np.stack([np.stack([cos_th, sin_th], -1),
                              self.tangential_weight * np.stack([-sin_th, cos_th], -1)], axis=1)   # (P, 2, 2)
            object.__setattr__(self, "basis", basis * np.sqrt(self.part_weight)[:, None, None])
        else:
            object.__setattr__(self, "basis", np.zeros((0, 2, 2)))

    @property
    def n_rows(self) -> int:
        """Residual rows per frame: 2 per part (line), 2 per joint (point), 4 per part (normal_tangential)."""
        return {"line": 2, "point": 2, "normal_tangential": 4}[self.kind] * (
            len(self.joint_names) if self.kind == "point" else len(self.part_names))

    def residuals(self, u: np.ndarray, du: np.ndarray | None = None):
        """Weighted residual rows (model - target) and, when ``du`` is given, their Jacobian.

        Args:
            u: ``(N, K, 2)`` projected joints, pixels, in ``joint_names`` order.
            du: ``(N, K, 2, Q)`` derivatives of ``u`` with respect to Q parameters.

        Returns:
            ``r (N, n_rows)`` pixels, or ``(r, J)`` with ``J (N, n_rows, Q)``.
        """
        if self.kind == "point":
            w = np.sqrt(self.joint_weight)[:, None]
            r = ((u - self.xy) * w).reshape(len(u), self.n_rows)
            return r if du is None else (r, (du * w[..., None]).reshape(len(u), self.n_rows, du.shape[-1]))
        if self.kind == "normal_tangential":
            r = np.einsum("npec,pbc->npeb", u[:, self.ends] - self.xy[self.ends], self.basis)
            if du is None:
                return r.reshape(len(u), self.n_rows)
            dr = np.einsum("npecq,pbc->npebq", du[:, self.ends], self.basis)
            return r.reshape(len(u), self.n_rows), dr.reshape(len(u), self.n_rows, du.shape[-1])
        cos_th, sin_th, _ = self.lines
        e = line_distances(u[:, self.ends], *self.lines)
        r = self._cholesky_rows(e).reshape(len(u), self.n_rows)
        if du is None:
            return r
        dends = du[:, self.ends]                                      # (N, P, 2, 2, Q)
        de = dends[..., 0, :] * cos_th[:, None, None] + dends[..., 1, :] * sin_th[:, None, None]
        return r, self._cholesky_rows(de).reshape(len(u), self.n_rows, du.shape[-1])

    def _cholesky_rows(self, e: np.ndarray) -> np.ndarray:
        """``(N, P, 2, ...)`` endpoint distances (or their derivatives) -> weighted Cholesky rows, same shape."""
        w = np.sqrt(self.part_weight).reshape((-1,) + (1,) * (e.ndim - 2))
        rows = np.stack([(e[:, :, 0] + 0.5 * e[:, :, 1]) / _SQRT3, 0.5 * e[:, :, 1]], axis=2)
        return rows * w

    def part_rms(self, u: np.ndarray) -> np.ndarray:
        """``(N, K, 2)`` projected joints, pixels -> ``(N, P)`` unweighted per-part residuals ``e'_k``, RMS pixels.

        line: ``sqrt((e1^2 + e1 e2 + e2^2) / 3)``, the RMS distance along the projected segment to the clicked line;
        point: ``sqrt(mean of the two endpoints' squared distances)``; normal_tangential: the same with the
        tangential component weighted.
        """
        if self.kind == "line":
            e = line_distances(u[:, self.ends], *self.lines)
            rows = np.stack([(e[..., 0] + 0.5 * e[..., 1]) / _SQRT3, 0.5 * e[..., 1]], axis=-1)
            return np.sqrt((rows ** 2).sum(-1))
        if self.kind == "normal_tangential":
            w = np.sqrt(self.part_weight)[:, None, None]
            r = np.einsum("npec,pbc->npeb", u[:, self.ends] - self.xy[self.ends], self.basis / w)
            return np.sqrt((r ** 2).sum(-1).mean(-1))
        sq = ((u - self.xy) ** 2).sum(-1)                             # (N, K)
        return np.sqrt(sq[:, self.ends].mean(-1))


def build_targets(clicks, parts: tuple[LimbPart, ...], kind: str, min_parts: int = 3,
                  tangential_weight: float | None = None) -> Targets:
    """Select the parts whose two joints were both clicked and gather what the fit needs.

    Args:
        clicks: a ``match.Clicks``.
        parts: candidate limb parts, e.g. ``PARTS_4`` (paper) or ``PARTS_8``.
        kind: one of :data:`RESIDUALS`.
        min_parts: fewest usable parts accepted.
        tangential_weight: see :class:`Targets` (None: the ``[match]`` default).

    Raises:
        InputError: fewer than ``min_parts`` usable parts (the message lists what each part lacks), or a part
            whose two clicks coincide (line residual).
        ValueError: unknown ``kind``.
    """
    if kind not in RESIDUALS:
        raise ValueError(f"residual must be one of {RESIDUALS}, got {kind!r}")
    if tangential_weight is None:
        tangential_weight = MatchConfig.default("tangential_weight")
    clicked = dict(zip(clicks.joint_names, range(len(clicks))))
    usable = [p for p in parts if p.proximal in clicked and p.distal in clicked]
    if len(usable) < min_parts:
        lacking = {p.name: [j for j in (p.proximal, p.distal) if j not in clicked] for p in parts if p not in usable}
        raise InputError(f"clicks: {len(usable)} usable parts, at least {min_parts} are needed; "
                         f"a part needs both its joints clicked, missing: {lacking}")
    joints = tuple(dict.fromkeys(j for p in usable for j in (p.proximal, p.distal)))
    rows = [clicked[j] for j in joints]
    if np.ptp(clicks.xy[rows], axis=0).max() < 1.0:
        raise InputError("clicks: all clicked joints lie within 1 px of each other; no viewpoint can be fitted")
    conf = clicks.confidence[rows]
    ends = np.array([[joints.index(p.proximal), joints.index(p.distal)] for p in usable], dtype=int)
    return Targets(kind, tuple(p.name for p in usable), joints, clicks.xy[rows], ends, conf,
                   np.minimum(conf[ends[:, 0]], conf[ends[:, 1]]), tangential_weight, clicks.image_wh)

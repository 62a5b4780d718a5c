"""Units and up axis of imported motion files: named, detected from the body where unambiguous, else required.

Inside mitori a motion is in metres with z up. Mocap files come in metres, centimetres, millimetres, inches or a
skeleton's own unit, and with y or z up. Both are told apart from the body itself:

- **units**: the median distance from the shoulders' midpoint to the ankles' midpoint over the clip is 0.6-2.0 m
  for a person in any pose (a squat to a tall adult standing; a distance, so lying or upside down counts too). A
  file whose body measures 60-200 in some unit is in cm, 600-2000 mm, 0.6-2.0 m. Anything else (a CMU skeleton's
  1/0.45 inch unit gives ~23, inches ~51) is ambiguous and the unit must be given.
- **up**: the axis (with its sign) along which the ankles-to-shoulders vector points within 45 degrees in at least
  80 % of the frames. A clip spent lying down has none, and the axis must be given.
"""

from __future__ import annotations

import numpy as np

from base.errors import InputError

#: Metres per unit of each unit name a file or option may give.
UNITS_M = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254, "ft": 0.3048}
#: Median shoulders-to-ankles distance of a person in any pose, metres: the window units detection accepts.
BODY_SPAN_M = (0.6, 2.0)
#: Share of frames whose ankles-to-shoulders direction must lie within 45 degrees of the detected up axis.
UP_AGREEMENT = 0.8
AXES = ("x", "y", "z", "-x", "-y", "-z")
#: ``z_from_file`` rotation for each up axis: the smallest rotation that takes that axis onto +z. y up is the
#: same rotation TRC files have always been read with: (x, y, z) -> (x, -z, y).
Z_UP_FROM = {
    "z": np.eye(3),
    "-z": np.diag([1.0, -1.0, -1.0]),
    "y": np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]]),
    "-y": np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]]),
    "x": np.array([[0, 0, -1.0], [0, 1.0, 0], [1.0, 0, 0]]),
    "-x": np.array([[0, 0, 1.0], [0, 1.0, 0], [-1.0, 0, 0]]),
}
_SHOULDERS, _ANKLES = ("left_shoulder", "right_shoulder"), ("left_ankle", "right_ankle")


def unit_scale(units, where: str = "units") -> float:
    """Metres per file unit of ``units``: a name in :data:`UNITS_M` or a positive number (metres per unit).

    Raises:
        InputError: anything else (names ``where``, the option or key that gave it).
    """
    if isinstance(units, str) and units.strip().lower() in UNITS_M:
        return UNITS_M[units.strip().lower()]
    if isinstance(units, (int, float)) and not isinstance(units, bool) and np.isfinite(units) and units > 0:
        return float(units)
    raise InputError(f"{where} must be one of {', '.join(UNITS_M)} or metres per unit (a positive number), "
                     f"got {units!r}")


def check_axis(up, where: str = "up") -> str:
    """``up`` if it is one of :data:`AXES`, else InputError naming ``where``."""
    if isinstance(up, str) and up.strip().lower() in AXES:
        return up.strip().lower()
    raise InputError(f"{where} must be one of {', '.join(AXES)}, got {up!r}")


def _mid(xyz: np.ndarray, names, pair) -> np.ndarray | None:
    """``(F, 3)`` midpoint of the two named joints, or None when the motion lacks either."""
    if not all(n in names for n in pair):
        return None
    return xyz[:, [names.index(n) for n in pair]].mean(1)


def body_span(xyz: np.ndarray, names) -> float | None:
    """Median over frames of the shoulders-to-ankles distance ``(F, J, 3)`` -> file units; None without them."""
    top, bottom = _mid(xyz, names, _SHOULDERS), _mid(xyz, names, _ANKLES)
    if top is None or bottom is None:
        return None
    span = np.linalg.norm(top - bottom, axis=-1)
    span = span[np.isfinite(span)]
    return float(np.median(span)) if span.size else None


def detect_units(xyz: np.ndarray, names) -> tuple[str | None, str]:
    """The unit (``"m"``, ``"cm"`` or ``"mm"``) in which the body has a person's size, and how that was decided.

    Returns:
        ``(unit or None, explanation)``; None when no unit gives a plausible body (see the module docstring).
    """
    span = body_span(xyz, names)
    if span is None:
        return None, "the motion has no shoulders and ankles to measure the body by"
    lo, hi = BODY_SPAN_M
    for unit in ("m", "cm", "mm"):
        if lo <= span * UNITS_M[unit] <= hi:
            return unit, f"shoulders to ankles {span:.4g} {unit}"
    return None, (f"shoulders to ankles measure {span:.4g} file units, a person's size ({lo}-{hi} m) in none of "
                  "m, cm, mm")


def detect_up(xyz: np.ndarray, names) -> tuple[str | None, str]:
    """The file's up axis (one of :data:`AXES`) from the ankles-to-shoulders direction, and how it was decided.

    Returns:
        ``(axis or None, explanation)``; None when no axis holds in :data:`UP_AGREEMENT` of the frames.
    """
    top, bottom = _mid(xyz, names, _SHOULDERS), _mid(xyz, names, _ANKLES)
    if top is None or bottom is None:
        top, bottom = top, _mid(xyz, names, ("left_hip", "right_hip"))
        if top is None or bottom is None:
            return None, "the motion has no shoulders and ankles (or hips) to find the up axis by"
    v = top - bottom
    length = np.linalg.norm(v, axis=-1)
    ok = np.isfinite(length) & (length > 0)
    if not ok.any():
        return None, "no frame has both shoulders and ankles"
    u = v[ok] / length[ok, None]
    shares = {axis: float(np.mean(u @ (Z_UP_FROM[axis].T @ [0, 0, 1.0]) > np.cos(np.pi / 4))) for axis in AXES}
    best = max(AXES, key=lambda a: shares[a])
    if shares[best] >= UP_AGREEMENT:
        return best, f"shoulders above ankles along {best} in {100 * shares[best]:.0f}% of frames"
    return None, (f"the ankles-to-shoulders direction stays within 45 degrees of one axis in at most "
                  f"{100 * shares[best]:.0f}% of frames (need {100 * UP_AGREEMENT:.0f}%)")


def z_up(xyz: np.ndarray, up: str) -> np.ndarray:
    """``(..., 3)`` points of a file whose up axis is ``up`` -> z up (a proper rotation; NaN stays NaN)."""
    return np.asarray(xyz, float) @ Z_UP_FROM[check_axis(up)].T

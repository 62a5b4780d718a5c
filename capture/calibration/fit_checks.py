"""Checks of a finished intrinsics fit: is it a camera at all, and what does it leave undetermined.

A fit can converge to nonsense and still return: on the Pose2Sim demo, one wrong grid among six views drove
OpenCV to fx = 18 000 px, k3 = 30 000 and a reprojection RMS of 30 px. :func:`fit_failure` turns such a fit into
a failed result with one reason; :func:`fit_warnings` says what a fit that passed leaves weakly determined.

- **RMS**: above ``max_rms_px`` (a board's corners are found to a few tenths of a pixel).
- **Focal length**: fx and fy within ``[min_focal_ratio, max_focal_ratio]`` times the image's larger side,
  and their standard deviation at most ``max_focal_std_rel`` of them (when OpenCV reports it).
- **Distortion monotonic over the image**: the distorted radius must grow with the undistorted one out to the
  image's farthest corner; a lens model that folds back maps two directions to one pixel (typical of high
  order coefficients fitted to views near the centre).
- **Principal point** (a warning): its standard deviation above ``max_principal_std_px``, or corners spanning
  less than ``min_span`` of the image width or height. The standard deviation assumes the lens model is right
  and counts only the corner noise; on the demo it is 2-3 px while the principal point is 15-47 px from the
  Qualisys one, because every view is in the central half of the image height. Hence the span test.
"""

from __future__ import annotations

import numpy as np

from capture.calibration.config import CalibrateConfig

_STD_NAMES = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3")


def named_std(std_intrinsics: np.ndarray | None) -> dict[str, float]:
    """OpenCV's ``stdDeviationsIntrinsics`` (fx, fy, cx, cy, k1, k2, p1, p2, k3, ...) as a dict; {} when None."""
    if std_intrinsics is None:
        return {}
    values = np.asarray(std_intrinsics, float).ravel()
    return {name: float(v) for name, v in zip(_STD_NAMES, values)}


def distortion_fold(K: np.ndarray, dist: np.ndarray, fisheye: bool, image_wh) -> float | None:
    """Where the lens model stops being monotonic inside the image, as a share of the farthest corner's radius.

    The distorted radius ``r_d`` (pinhole: ``r (1 + k1 r^2 + k2 r^4 + k3 r^6)`` in normalised coordinates;
    fisheye: ``theta (1 + k1 theta^2 + ... + k4 theta^8)``) must increase with the undistorted radius until it
    reaches the normalised radius of the image corner farthest from the principal point. Tangential terms are
    left out (they are small where this matters).

    Returns:
        None when monotonic over the image; otherwise ``r_d`` at the fold over the farthest corner's ``r_d``.
    """
    w, h = image_wh
    corners = np.array([[0, 0], [w - 1, 0], [0, h - 1], [w - 1, h - 1]], float)
    rd_max = np.max(np.hypot((corners[:, 0] - K[0, 2]) / K[0, 0], (corners[:, 1] - K[1, 2]) / K[1, 1]))
    if fisheye:
        r = np.linspace(0, np.pi / 2, 4001)[1:]
        k = np.asarray(dist, float)[:4]
        rd = r * (1 + k[0] * r ** 2 + k[1] * r ** 4 + k[2] * r ** 6 + k[3] * r ** 8)
    else:
        r = np.linspace(0, 20 * rd_max, 40001)[1:]  # far beyond any sane lens: a model must reach rd_max before
        k1, k2, _, _, k3 = np.asarray(dist, float)[:5]
        rd = r * (1 + k1 * r ** 2 + k2 * r ** 4 + k3 * r ** 6)
    falls = np.flatnonzero(np.diff(rd) <= 0)
    reached = np.flatnonzero(rd >= rd_max)
    if reached.size and (not falls.size or falls[0] >= reached[0]):
        return None
    return float(rd[falls[0]] / rd_max) if falls.size else float(rd.max() / rd_max)


def fit_failure(K: np.ndarray, dist: np.ndarray, fisheye: bool, image_wh, rms_px: float, std: dict,
                conf: CalibrateConfig) -> str:
    """Why a finished fit is not a usable camera ("" when it is)."""
    if not np.isfinite(rms_px) or rms_px > conf.max_rms_px:
        return f"the fit did not converge to the corners: RMS {rms_px:.2f} px > calibrate.max_rms_px {conf.max_rms_px}"
    side = max(image_wh)
    for name, f in (("fx", K[0, 0]), ("fy", K[1, 1])):
        if not conf.min_focal_ratio * side <= f <= conf.max_focal_ratio * side:
            return (f"implausible focal length {name} = {f:.0f} px (expected {conf.min_focal_ratio * side:.0f}-"
                    f"{conf.max_focal_ratio * side:.0f} px for a {image_wh[0]}x{image_wh[1]} image)")
        if std.get(name, 0.0) > conf.max_focal_std_rel * f:
            return (f"focal length undetermined: {name} = {f:.0f} +- {std[name]:.0f} px (more than "
                    f"{100 * conf.max_focal_std_rel:.0f}%); record views with the board tilted")
    fold = distortion_fold(K, dist, fisheye, image_wh)
    if fold is not None:
        return (f"the distortion model folds back at {100 * fold:.0f}% of the image's corner radius (coefficients "
                f"{np.round(dist, 3).tolist()}): record views with the board near the image edges")
    return ""


def fit_warnings(K: np.ndarray, xy: np.ndarray, image_wh, std: dict, conf: CalibrateConfig) -> list[str]:
    """What a fit from the corners ``xy (N, 2)`` leaves weakly determined: the principal point."""
    if conf.fix_principal_point:
        return []
    w, h = image_wh
    span_x, span_y = np.ptp(xy[:, 0]) / w, np.ptp(xy[:, 1]) / h
    pp_std = max(std.get("cx", 0.0), std.get("cy", 0.0))
    cues = []
    if min(span_x, span_y) < conf.min_span:
        axis = "height" if span_y < span_x else "width"
        cues.append(f"the corners span only {100 * min(span_x, span_y):.0f}% of the image {axis}")
    if pp_std > conf.max_principal_std_px:
        cues.append(f"its standard deviation is {pp_std:.1f} px")
    if not cues:
        return []
    return [f"principal point ({K[0, 2]:.0f}, {K[1, 2]:.0f}) poorly constrained: {' and '.join(cues)}; record "
            "views with the board near the image corners, or set calibrate.fix_principal_point=true to fix it "
            "at the image centre"]

"""Footage whose frame size differs from the calibration's image size: which sizes are used as they are, and how.

Video encoders store frames in whole 16-pixel macroblocks and crop the rest away: the Pose2Sim demo's
Qualisys cameras deliver 1088x1920 images (the calibration's size) while two of its videos are 1080x1920. A
frame that is a few pixels narrower (or shorter) than the calibration's image is taken to be that image
cropped on the right (or bottom): pixel coordinates are unchanged, since the principal point is measured from
the top-left corner. The other readings (a centred crop, a rescale) cannot be told apart from the frames alone;
the choice is reported, never silent. Anything else (larger, rotated, rescaled) is refused.
"""

from __future__ import annotations

from dataclasses import dataclass

from base.errors import InputError

MAX_CROP_PX = 16          # one macroblock: the most an encoder's cropping removes from either dimension


@dataclass(frozen=True)
class SizePolicy:
    """How a footage size relates to a calibration's image size.

    Attributes:
        policy: ``"same"`` (sizes equal) or ``"cropped"`` (the footage is the calibration's image cropped at the
            right and/or bottom edge; pixel coordinates unchanged).
        footage_wh: ``(width, height)`` of the footage, pixels.
        calibration_wh: ``(width, height)`` of the calibration's image, pixels.
        warning: what was assumed, for the console; empty when the sizes are equal.
    """

    policy: str
    footage_wh: tuple[int, int]
    calibration_wh: tuple[int, int]
    warning: str = ""


def match_calibration_size(footage_wh, calibration_wh, label: str = "footage") -> SizePolicy:
    """Compare a footage frame size with a calibration's image size and say how the footage is used.

    Args:
        footage_wh: ``(width, height)`` of the frames, pixels.
        calibration_wh: ``(width, height)`` of the calibration's image for that camera, pixels.
        label: names the footage (a file, a camera) in the warning and the error.

    Returns:
        A :class:`SizePolicy`: ``"same"``, or ``"cropped"`` with a warning when the footage is at most
        ``MAX_CROP_PX`` narrower and/or shorter (assumed cropped at the right/bottom, coordinates unchanged).

    Raises:
        InputError: the footage is larger than the calibration's image in a dimension, smaller by more than
            ``MAX_CROP_PX``, or looks rotated.
    """
    fw, fh = (int(v) for v in footage_wh)
    cw, ch = (int(v) for v in calibration_wh)
    if (fw, fh) == (cw, ch):
        return SizePolicy("same", (fw, fh), (cw, ch))
    sizes = f"{label} is {fw}x{fh} but the calibration's image is {cw}x{ch}"
    if (fw, fh) == (ch, cw):
        raise InputError(f"{sizes}: the frames look rotated by 90 degrees; rotate the video or calibrate it as it is")
    if fw > cw or fh > ch:
        raise InputError(f"{sizes}: frames larger than the calibrated image cannot come from that camera setting")
    if cw - fw > MAX_CROP_PX or ch - fh > MAX_CROP_PX:
        raise InputError(f"{sizes}: more than {MAX_CROP_PX} px smaller, which is a rescale or a different camera "
                         "setting, not an encoder's crop; calibrate at the footage's size")
    edges = [edge for edge, cut in (("right", cw - fw), ("bottom", ch - fh)) if cut]
    warning = (f"{sizes}: assuming the frames are the calibrated image cropped at the {' and '.join(edges)} "
               f"({cw - fw} x {ch - fh} px, as video encoders crop to whole macroblocks); pixel coordinates are "
               "used unchanged")
    return SizePolicy("cropped", (fw, fh), (cw, ch), warning)

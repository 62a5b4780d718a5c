"""Footage frame sizes against a calibration's image size."""

from __future__ import annotations

import pytest

from base.errors import InputError
from capture.footage import match_calibration_size


def test_equal_sizes():
    policy = match_calibration_size((1088, 1920), (1088, 1920))
    assert policy.policy == "same" and policy.warning == ""


def test_the_demo_narrower_frames_are_a_right_crop():
    policy = match_calibration_size((1080, 1920), (1088, 1920), "cam01.mp4")
    assert policy.policy == "cropped"
    assert "cam01.mp4 is 1080x1920 but the calibration's image is 1088x1920" in policy.warning
    assert "cropped at the right (8 x 0 px" in policy.warning and "unchanged" in policy.warning


def test_shorter_and_narrower():
    assert "right and bottom" in match_calibration_size((1912, 1080), (1920, 1088)).warning


@pytest.mark.parametrize("footage, message", [
    ((1920, 1088), "rotated"),
    ((1096, 1920), "larger than the calibrated image"),
    ((540, 960), "more than 16 px smaller"),
    ((1088, 1900), "more than 16 px smaller"),
])
def test_incompatible_sizes_are_refused(footage, message):
    with pytest.raises(InputError, match=message):
        match_calibration_size(footage, (1088, 1920), "cam03")

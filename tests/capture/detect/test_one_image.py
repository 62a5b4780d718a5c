"""One image, one person (capture.detect.detect_image): the region looked in, the person chosen, the pixels."""

from __future__ import annotations

import numpy as np
from fake_pose import JOINTS, BrightSquares, person

from capture.detect.one_image import MIN_REGION_PX, clip_region, detect_image, detect_region, region_around

SMALL, LARGE = (60, 50, 40), (300, 200, 80)        # squares: top-left x, y, side (pixels)


def image_with_two_people() -> np.ndarray:
    image = np.full((400, 640, 3), 30, np.uint8)
    for x, y, side in (SMALL, LARGE):
        image[y:y + side, x:x + side] = 255
    return image


def truth(square) -> np.ndarray:
    x, y, side = square
    return person((x + (side - 1) / 2, y + (side - 1) / 2), size=float(side)).xy[0]


def test_the_largest_person_without_clicks():
    found, region = detect_image(image_with_two_people(), BrightSquares())
    assert len(found) == 1 and region == (0, 0, 640, 400)
    np.testing.assert_allclose(found.xy[0], truth(LARGE), atol=1e-9)


def test_the_person_nearest_the_clicks():
    near = np.full((len(JOINTS), 2), np.nan)
    near[1:3] = truth(SMALL)[1:3] + 7.0               # two clicked shoulders, a little off
    backend = BrightSquares()
    found, region = detect_image(image_with_two_people(), backend, near=near)
    np.testing.assert_allclose(found.xy[0], truth(SMALL), atol=1e-9)
    # the shoulders are 16 px apart: squares of 2 x 16 px (grown to 64, 65 whole pixels at a half-pixel centre)
    # and 4 x 16 px (the same, looked in once) around them, then the whole image; the first holds the small person
    assert backend.shapes == [(65, 65), (400, 640)] and region == (54, 32, 119, 97)


def test_a_region_is_looked_in_first_and_its_pixels_are_the_images():
    backend = BrightSquares()
    found, region = detect_image(image_with_two_people(), backend, regions=[(20.5, 10, 130, 120)])
    assert backend.shapes == [(110, 110)] and region == (20.5, 10, 130, 120)   # rows 10..119, columns 20..129
    np.testing.assert_allclose(found.xy[0], truth(SMALL), atol=1e-9)          # not the crop's pixels
    np.testing.assert_allclose(found.roi[0, :2], truth(SMALL)[0] + [0, 0.5 * SMALL[2]], atol=1e-9)
    assert len(detect_region(image_with_two_people(), backend, (500, 300, 640, 400))) == 0
    nobody, where = detect_image(np.zeros((50, 80, 3), np.uint8), backend, near=truth(SMALL))
    assert len(nobody) == 0 and where is None


def test_regions_around_points_and_inside_the_image():
    points = np.array([[100.0, 100.0], [140.0, 180.0], [np.nan, np.nan]])
    x0, y0, x1, y1 = region_around(points, (640, 400), 2.0)
    assert (x1 - x0, y1 - y0) == (160, 160) and (x0 + x1, y0 + y1) == (240, 280)
    assert region_around(points[[0, 2]], (640, 400), 2.0) is None          # one point says nothing of a size
    assert clip_region((630, -20, 700, 10), (640, 400)) == (640 - MIN_REGION_PX, 0, 640, MIN_REGION_PX)
    assert clip_region((5, 5, 6, 6), (30, 20)) == (0, 0, 30, 20)           # at most the image

"""BlazePose's pre/post-processing: anchors, decoding, weighted NMS, rotated crops and their inverse."""

from __future__ import annotations

import cv2
import numpy as np

from capture.detect import blazepose_geometry as geo


def test_anchors():
    anchors = geo.ssd_anchors()
    assert anchors.shape == (2254, 2)
    # stride 8: 28 x 28 cells, 2 anchors each, centred in their cell, row by row
    np.testing.assert_allclose(anchors[:4], [[0.5 / 28, 0.5 / 28]] * 2 + [[1.5 / 28, 0.5 / 28]] * 2)
    np.testing.assert_allclose(anchors[1568], [0.5 / 14, 0.5 / 14])          # stride 16 starts
    np.testing.assert_allclose(anchors[1568 + 392:1568 + 392 + 6], [[0.5 / 7, 0.5 / 7]] * 6)   # strides 32 x 3
    np.testing.assert_allclose(anchors[-1], [6.5 / 7, 6.5 / 7])


def test_decoding_offsets_from_the_anchor():
    anchors = np.array([[0.25, 0.5], [0.75, 0.5]])
    raw = np.zeros((2, 12))
    raw[0, :4] = [22.4, -11.2, 44.8, 89.6]                  # pixels of the 224 input
    raw[0, 4:6] = [0.0, 22.4]
    boxes, points, scores = geo.decode_detections(raw, np.array([3.0, -3.0]), anchors, 0.5)
    assert scores.shape == (1,) and abs(scores[0] - 1 / (1 + np.exp(-3))) < 1e-12
    np.testing.assert_allclose(boxes[0], [0.35 - 0.1, 0.45 - 0.2, 0.35 + 0.1, 0.45 + 0.2])
    np.testing.assert_allclose(points[0, 0], [0.25, 0.6])


def test_weighted_nms_averages_overlapping_boxes():
    boxes = np.array([[0.0, 0.0, 1.0, 1.0], [0.1, 0.0, 1.1, 1.0], [5.0, 5.0, 6.0, 6.0]])
    points = np.zeros((3, 4, 2))
    points[:, 0, 0] = [0.0, 1.0, 9.0]
    scores = np.array([0.9, 0.6, 0.7])
    out_boxes, out_points, out_scores = geo.weighted_nms(boxes, points, scores)
    np.testing.assert_allclose(out_scores, [0.9, 0.7])
    np.testing.assert_allclose(out_boxes[0], (0.9 * boxes[0] + 0.6 * boxes[1]) / 1.5)
    np.testing.assert_allclose(out_points[:, 0, 0], [0.6 / 1.5, 9.0])
    assert geo.weighted_nms(np.zeros((0, 4)), np.zeros((0, 4, 2)), np.zeros(0))[2].shape == (0,)


def test_rect_points_up_the_body():
    """Scale point straight above the centre (image y down): no rotation; to the right: a quarter turn."""
    up = geo.rect_from_alignment(np.array([100.0, 200.0]), np.array([100.0, 120.0]))
    np.testing.assert_allclose(up, [100, 200, 2 * 80 * 1.25, 0.0], atol=1e-12)
    right = geo.rect_from_alignment(np.array([100.0, 200.0]), np.array([180.0, 200.0]))
    np.testing.assert_allclose(right[3], np.pi / 2)


def test_crop_and_map_back_are_inverse():
    """A dot drawn in the frame shows up in the rotated crop where to_image maps it back from."""
    image = np.zeros((300, 400, 3), np.uint8)
    cv2.circle(image, (250, 120), 3, (255, 255, 255), -1)
    rect = np.array([220.0, 150.0, 160.0, 0.7])
    patch = geo.crop(image, rect, 64, cv2.BORDER_CONSTANT)
    ys, xs = np.nonzero(patch[..., 0] > 128)
    found = geo.to_image(np.array([xs.mean(), ys.mean()]), rect, 64)
    np.testing.assert_allclose(found, [250, 120], atol=1.0)               # a 2.5-px tensor pixel, sampled
    corners = geo.to_image(np.array([[0.0, 0.0], [64.0, 64.0]]), rect, 64)
    np.testing.assert_allclose(np.linalg.norm(corners[1] - corners[0]), 160 * np.sqrt(2))


def test_letterboxed_frame_maps_the_tensor_centre_to_the_frame_centre():
    rect = geo.image_square((1080, 1920))
    np.testing.assert_allclose(geo.to_image(np.array([112.0, 112.0]), rect, 224), [540, 960])
    np.testing.assert_allclose(geo.to_image(np.array([0.0, 0.0]), rect, 224), [540 - 960, 0])


def test_heatmap_refinement_moves_to_the_peak():
    heat = np.full((64, 64, 2), -10.0)
    heat[20, 30, 0] = 5.0                                   # a confident peak near landmark 0
    xy = np.array([[31.5 / 64, 21.2 / 64], [10 / 64, 10 / 64]])
    refined = geo.refine_from_heatmap(xy, heat)
    # sigmoid(5) = 0.993 at the peak dominates 48 cells of sigmoid(-10) = 4.5e-5
    np.testing.assert_allclose(refined[0], [30 / 64, 20 / 64], atol=2e-4)
    np.testing.assert_array_equal(refined[1], xy[1])        # no confident cell: unchanged
    outside = geo.refine_from_heatmap(np.array([[1.2, 0.5], [-0.1, 0.5]]), heat)
    np.testing.assert_array_equal(outside, [[1.2, 0.5], [-0.1, 0.5]])

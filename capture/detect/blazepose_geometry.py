"""BlazePose's pre- and post-processing, as MediaPipe's pose graphs define it, in pixels of the original frame.

The reference is MediaPipe's public graphs (``pose_detection_cpu.pbtxt``, ``pose_detection_to_roi.pbtxt``,
``pose_landmark_by_roi_cpu.pbtxt``, ``pose_landmarks_to_roi.pbtxt``) and the calculators they name; the option
values below are theirs. MediaPipe works in coordinates normalised by the image size; here every region is a
square in pixels, ``rect = (cx, cy, side, rotation)``, and a model's input tensor of ``n x n`` pixels covers it
so that tensor coordinate (0, 0) is the square's (rotated) top-left corner and (n, n) its bottom-right one,
as MediaPipe's OpenCV converter maps them (``boxPoints`` corners onto the tensor's corners). Sampling and mapping
back use the same affine matrix, so landmarks land in OpenCV pixel coordinates of the original frame.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

DETECTOR_SIZE = 224            # pose_detection.tflite input, pixels
LANDMARK_SIZE = 256            # pose_landmark_full.tflite input, pixels
ROI_SCALE = 1.25               # RectTransformationCalculator scale_x = scale_y around the alignment points
NMS_IOU = 0.3                  # NonMaxSuppressionCalculator min_suppression_threshold (weighted)
HEATMAP_KERNEL = 7             # RefineLandmarksFromHeatmapCalculator kernel_size
HEATMAP_MIN_CONFIDENCE = 0.5   # ... min_confidence_to_refine (its default)


def ssd_anchors() -> np.ndarray:
    """``(2254, 2)`` anchor centres of the pose detector, normalised to the 224-px input.

    SsdAnchorsCalculator with 5 layers, strides 8, 16, 32, 32, 32, one aspect ratio plus the interpolated one
    (2 anchors per layer and cell), fixed anchor size (every anchor is 1 x 1, so only centres matter). Layers of
    equal stride share one feature map: 28x28x2 + 14x14x2 + 7x7x6 = 2254.
    """
    strides = [8, 16, 32, 32, 32]
    centres = []
    layer = 0
    while layer < len(strides):
        same = [k for k in range(layer, len(strides)) if strides[k] == strides[layer]]
        per_cell = 2 * len(same)
        cells = math.ceil(DETECTOR_SIZE / strides[layer])
        ys, xs = np.meshgrid((np.arange(cells) + 0.5) / cells, (np.arange(cells) + 0.5) / cells, indexing="ij")
        grid = np.stack([xs.ravel(), ys.ravel()], axis=1)
        centres.append(np.repeat(grid, per_cell, axis=0))
        layer = same[-1] + 1
    return np.concatenate(centres)


def decode_detections(raw_boxes: np.ndarray, raw_scores: np.ndarray, anchors: np.ndarray, min_score: float):
    """The detector's raw outputs -> boxes, keypoints and scores of the anchors that pass ``min_score``.

    Args:
        raw_boxes: ``(2254, 12)``: box centre x, y, width, height, then 4 keypoints (x, y), in input pixels
            relative to the anchor centre (TensorsToDetectionsCalculator, reverse_output_order).
        raw_scores: ``(2254,)`` logits (clipped to +-100, then a sigmoid).
        anchors: ``(2254, 2)`` from :func:`ssd_anchors`.
        min_score: keep scores >= this.

    Returns:
        ``boxes (N, 4)`` xmin, ymin, xmax, ymax and ``keypoints (N, 4, 2)``, normalised to the input tensor, and
        ``scores (N,)``. Keypoint 0 is the hip centre, 1 sets the full-body circle's radius, 2 the shoulder
        centre, 3 the upper-body radius.
    """
    scores = 1.0 / (1.0 + np.exp(-np.clip(raw_scores.astype(np.float64), -100.0, 100.0)))
    keep = np.flatnonzero(scores >= min_score)
    raw = raw_boxes[keep].astype(np.float64) / DETECTOR_SIZE
    centre = raw[:, :2] + anchors[keep]
    half = raw[:, 2:4] / 2.0
    boxes = np.concatenate([centre - half, centre + half], axis=1)
    keypoints = raw[:, 4:12].reshape(-1, 4, 2) + anchors[keep][:, None]
    return boxes, keypoints, scores[keep]


def _iou(box: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    lo, hi = np.maximum(box[:2], boxes[:, :2]), np.minimum(box[2:], boxes[:, 2:])
    inter = np.prod(np.clip(hi - lo, 0.0, None), axis=1)
    area = lambda b: np.prod(np.clip(b[..., 2:] - b[..., :2], 0.0, None), axis=-1)  # noqa: E731
    union = area(box) + area(boxes) - inter
    return np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)


def weighted_nms(boxes: np.ndarray, keypoints: np.ndarray, scores: np.ndarray, iou: float = NMS_IOU):
    """MediaPipe's weighted non-maximum suppression: each surviving detection is the score-weighted mean of
    the boxes and keypoints that overlap the best remaining one by more than ``iou``; its score stays the best's.

    Returns ``boxes (M, 4)``, ``keypoints (M, 4, 2)``, ``scores (M,)``, best first.
    """
    order = np.argsort(-scores, kind="stable")
    out_boxes, out_points, out_scores = [], [], []
    while order.size:
        overlap = _iou(boxes[order[0]], boxes[order]) > iou
        group, order_next = order[overlap], order[~overlap]
        w = scores[group] / scores[group].sum()
        out_boxes.append(w @ boxes[group])
        out_points.append(np.tensordot(w, keypoints[group], axes=1))
        out_scores.append(scores[order[0]])
        order = order_next
    if not out_scores:
        return np.zeros((0, 4)), np.zeros((0, 4, 2)), np.zeros(0)
    return np.array(out_boxes), np.array(out_points), np.array(out_scores)


def image_square(image_wh) -> np.ndarray:
    """The rect of a whole frame letterboxed into a square (ImageToTensorCalculator keep_aspect_ratio)."""
    w, h = image_wh
    return np.array([w / 2.0, h / 2.0, float(max(w, h)), 0.0])


def rect_from_alignment(centre: np.ndarray, scale_point: np.ndarray) -> np.ndarray:
    """``(..., 2)`` pixels of the alignment points -> ``(..., 4)`` rects (AlignmentPointsRectsCalculator, then
    RectTransformationCalculator): centred on ``centre``, side 2 x their distance x 1.25, rotated so that the
    line from ``centre`` to ``scale_point`` points up (target angle 90 degrees)."""
    d = scale_point - centre
    side = 2.0 * np.linalg.norm(d, axis=-1) * ROI_SCALE
    angle = np.pi / 2.0 - np.arctan2(-d[..., 1], d[..., 0])
    angle = angle - 2.0 * np.pi * np.floor((angle + np.pi) / (2.0 * np.pi))   # into [-pi, pi)
    return np.concatenate([centre, side[..., None], angle[..., None]], axis=-1)


def tensor_to_image(rect: np.ndarray, n: int) -> np.ndarray:
    """``(2, 3)`` affine matrix taking pixel (u, v) of an ``n x n`` tensor covering ``rect`` to frame pixels."""
    cx, cy, side, angle = rect
    c, s = math.cos(angle), math.sin(angle)
    rot = np.array([[c, -s], [s, c]]) * (side / n)
    shift = np.array([cx, cy]) - rot @ np.array([n / 2.0, n / 2.0])
    return np.concatenate([rot, shift[:, None]], axis=1)


def crop(image_bgr: np.ndarray, rect: np.ndarray, n: int, border: int) -> np.ndarray:
    """``(n, n, 3)`` uint8 RGB sample of ``rect`` (bilinear; ``border`` is an OpenCV border mode)."""
    matrix = tensor_to_image(rect, n)
    patch = cv2.warpAffine(image_bgr, matrix, (n, n), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                           borderMode=border, borderValue=(0, 0, 0))
    return patch[..., ::-1]


def to_image(points: np.ndarray, rect: np.ndarray, n: int) -> np.ndarray:
    """``(..., 2)`` tensor pixels of an ``n x n`` tensor covering ``rect`` -> frame pixels."""
    matrix = tensor_to_image(rect, n)
    return points @ matrix[:, :2].T + matrix[:, 2]


def refine_from_heatmap(xy_norm: np.ndarray, heatmap: np.ndarray) -> np.ndarray:
    """RefineLandmarksFromHeatmapCalculator: move each landmark to the confidence-weighted mean cell of a 7x7
    window of its heatmap around it, where that window's best confidence reaches 0.5.

    Args:
        xy_norm: ``(K, 2)`` landmarks normalised to the tensor ([0, 1]).
        heatmap: ``(S, S, K)`` logits.

    Returns:
        ``(K, 2)`` refined normalised landmarks (unchanged outside the heatmap or where it is unsure).
    """
    size, _, k = heatmap.shape
    cell = np.trunc(xy_norm * size).astype(int)       # as C++'s float -> int conversion
    inside = np.all((cell >= 0) & (cell < size), axis=1)
    off = np.arange(HEATMAP_KERNEL) - (HEATMAP_KERNEL - 1) // 2
    rows = np.clip(cell[:, 1, None] + off, -1, size)                 # (K, 7); -1 / size mark the zero border
    cols = np.clip(cell[:, 0, None] + off, -1, size)
    padded = np.pad(1.0 / (1.0 + np.exp(-heatmap.astype(np.float64))), ((1, 1), (1, 1), (0, 0)))
    window = padded[rows[:, :, None] + 1, cols[:, None, :] + 1, np.arange(k)[:, None, None]]   # (K, 7, 7)
    total = window.sum((1, 2))
    ok = inside & (window.max((1, 2)) >= HEATMAP_MIN_CONFIDENCE) & (total > 0)
    row_mean = np.einsum("kij,ki->k", window, np.where(rows >= 0, rows, 0).astype(float)) / np.where(ok, total, 1)
    col_mean = np.einsum("kij,kj->k", window, np.where(cols >= 0, cols, 0).astype(float)) / np.where(ok, total, 1)
    refined = np.stack([col_mean, row_mean], axis=1) / size
    return np.where(ok[:, None], refined, xy_norm)

"""Validating and ordering a detected checkerboard grid: is it the board, and which corner is id 0.

OpenCV's detectors return a ``rows x cols`` array of points that can be wrong: on the Pose2Sim demo,
``findChessboardCornersSB`` (``EXHAUSTIVE``) returned for the same image, depending on what the process had
run before, grids with "corners" on the person's shirt below the board. Three tests, all on the grid alone:

- **inside the image**: every corner within the image bounds;
- **a plane**: a homography from the board to the image fits the corners to within ``GRID_RESIDUAL_SHARE``
  of the corner spacing (RMS). Good grids fit to 0.1-0.4 px on the demo, wrong ones to 69-110 px, about one
  spacing; lens distortion bends a good grid by a few percent of its spacing at most;
- **a checkerboard**: the image sampled at the square centres (the outer ring included) follows the black and
  white pattern, correlation at least ``MIN_PATTERN_CORRELATION`` (good views 0.9 and above).

Order: the grid is made orientation-preserving (board x, y map to image x, y without a mirror: a camera
sees the printed face). Then, when the board has an odd number of inner corners in one direction and an even
number in the other, a half turn swaps black and white squares, so the order is physically unique: id 0 is
the corner whose outer diagonal square (square (0, 0)) is black, as :meth:`Checkerboard.render` draws it.
Otherwise (both odd or both even) a half turn looks the same, and id 0 is the end nearer the image's top-left:
repeatable, not physical (such a board cannot tie several cameras together).
"""

from __future__ import annotations

import cv2
import numpy as np

GRID_RESIDUAL_SHARE = 0.2       # homography RMS above this share of the median corner spacing: not a board
MIN_PATTERN_CORRELATION = 0.5   # square-centre intensities vs the black/white pattern, below this: not a board


def board_points(cols: int, rows: int) -> np.ndarray:
    """``(rows * cols, 2)`` corner positions in squares (corner ``r * cols + c`` at ``(c + 1, r + 1)``)."""
    c, r = np.meshgrid(np.arange(cols), np.arange(rows))
    return np.stack([c.ravel() + 1.0, r.ravel() + 1.0], 1)


def grid_homography(xy: np.ndarray, cols: int, rows: int) -> tuple[np.ndarray, float]:
    """Least-squares homography board squares -> pixels of ``xy (rows * cols, 2)``, and its RMS residual (px)."""
    src = board_points(cols, rows)
    H, _ = cv2.findHomography(src, xy, 0)
    if H is None:
        return np.full((3, 3), np.nan), float("inf")
    fitted = cv2.perspectiveTransform(src[None], H)[0]
    return H, float(np.sqrt(np.mean(np.sum((fitted - xy) ** 2, axis=1))))


def spacing_px(xy: np.ndarray, cols: int) -> float:
    """Median distance between neighbouring corners along the rows of ``xy (rows * cols, 2)``, pixels."""
    return float(np.median(np.linalg.norm(np.diff(xy.reshape(-1, cols, 2), axis=1), axis=-1)))


def _orientation(H: np.ndarray, cols: int, rows: int) -> float:
    """Sign of the Jacobian of ``H`` at the grid's centre: > 0 when the board maps to the image unmirrored."""
    centre = np.array([(cols + 1) / 2, (rows + 1) / 2])
    pts = cv2.perspectiveTransform(np.array([[centre, centre + [1, 0], centre + [0, 1]]]), H)[0]
    dx, dy = pts[1] - pts[0], pts[2] - pts[0]
    return float(np.sign(dx[0] * dy[1] - dx[1] * dy[0]))


def pattern_correlation(gray: np.ndarray, H: np.ndarray, cols: int, rows: int) -> float:
    """Correlation of the image at every square's centre with the expected pattern (square (0, 0) black).

    Each square (``cols + 1`` by ``rows + 1``) is sampled at 9 points within a third of a square of its centre;
    squares whose centre falls outside the image are left out. 1: as rendered; -1: black and white swapped.
    """
    a, b = np.meshgrid(np.arange(cols + 1), np.arange(rows + 1))
    offsets = np.stack(np.meshgrid([-1 / 3, 0, 1 / 3], [-1 / 3, 0, 1 / 3]), -1).reshape(-1, 2)
    centres = np.stack([a.ravel() + 0.5, b.ravel() + 0.5], 1)
    pts = cv2.perspectiveTransform((centres[:, None] + offsets[None]).reshape(1, -1, 2), H)[0]
    h, w = gray.shape
    inside = ((pts >= 0) & (pts <= [w - 1, h - 1])).all(1).reshape(len(centres), -1).all(1)
    if inside.sum() < 4:
        return 0.0
    samples = cv2.remap(gray, pts[:, 0].astype(np.float32).reshape(1, -1), pts[:, 1].astype(np.float32).reshape(1, -1),
                        cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    value = samples.reshape(len(centres), -1).astype(float).mean(1)[inside]
    white = ((a.ravel() + b.ravel()) % 2 == 1)[inside].astype(float)
    if value.std() == 0:
        return 0.0
    return float(np.corrcoef(value, white)[0, 1])


def validate_grid(gray: np.ndarray, xy: np.ndarray, cols: int, rows: int) -> tuple[np.ndarray | None, str]:
    """Check a detected grid and put it in canonical order.

    Args:
        gray: ``(H, W)`` uint8 image the grid was found in.
        xy: ``(rows * cols, 2)`` corners in OpenCV's order (row by row), pixels.
        cols, rows: inner corners across and down.

    Returns:
        ``(xy in canonical order, "")``, or ``(None, reason)`` when the grid is not the board.
    """
    h, w = gray.shape
    if not np.isfinite(xy).all() or np.any(xy < 0) or np.any(xy > [w - 1, h - 1]):
        return None, "grid rejected: corners outside the image"
    H, residual = grid_homography(xy, cols, rows)
    spacing = spacing_px(xy, cols)
    if not residual <= GRID_RESIDUAL_SHARE * spacing:
        return None, (f"grid rejected: not a plane grid (homography residual {residual:.1f} px > "
                      f"{GRID_RESIDUAL_SHARE} x corner spacing {spacing:.1f} px)")
    if _orientation(H, cols, rows) < 0:  # mirrored order: reverse every row
        xy = xy.reshape(rows, cols, 2)[:, ::-1].reshape(-1, 2).copy()
        H, _ = grid_homography(xy, cols, rows)
    corr = pattern_correlation(gray, H, cols, rows)
    if (cols + rows) % 2 == 1:
        if corr < 0:  # a half turn swaps the colours on this board: id 0 is at the other end
            xy = xy[::-1].copy()
            corr = -corr
    else:
        if xy[0].sum() > xy[-1].sum():
            xy = xy[::-1].copy()
        corr = abs(corr)  # the printed colours of a symmetric board are not known
    if corr < MIN_PATTERN_CORRELATION:
        return None, (f"grid rejected: the squares do not show a checkerboard pattern (correlation {corr:.2f} < "
                      f"{MIN_PATTERN_CORRELATION})")
    return xy, ""

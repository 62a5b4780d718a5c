"""Calibration boards: ``Checkerboard`` and ``CharucoBoard``, each able to render and to detect itself.

Board frame: metres, origin at the outer top-left corner of the square grid, x along the columns, y along the
rows (down the printed board), z = x cross y, into the board (away from a camera that reads it). Corner ``k``
has board coordinates ``board.corners[k]``; detections name corners by these ids.

Pixels follow OpenCV: the centre of the top-left pixel is (0, 0). A texture rendered with ``px_per_square`` p
and margin ``m`` squares puts board point (X, Y) at pixel ``((X / square_m + m) p - 0.5, (Y / square_m + m) p - 0.5)``.

Detection fails softly: a blank image, a wrong-sized board or (for a checkerboard) a partial view gives a
falsy :class:`BoardDetection` with the reason, logged at debug level.

OpenCV 5 quirks wrapped here once: ``cv2.aruco.CharucoDetector.detectBoard`` replaced ``detectMarkers`` +
``interpolateCornersCharuco`` and returns corners as ``(N, 2)`` (4.x: ``(N, 1, 2)``); both shapes are accepted.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from functools import cached_property

import cv2
import numpy as np

from base.errors import InputError
from capture.calibration.checkerboard_grid import validate_grid

log = logging.getLogger(__name__)

_SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-3)


@dataclass(frozen=True, eq=False)
class BoardDetection:
    """Corners of a board found in one image; falsy when nothing usable was found.

    Attributes:
        ids: ``(N,)`` corner ids (rows of ``board.corners``), ascending.
        xy: ``(N, 2)`` sub-pixel corner positions, pixels (OpenCV convention).
        image_wh: ``(2,)`` width and height of the image, pixels.
        reason: why the detection failed ("" when it succeeded).
    """

    ids: np.ndarray
    xy: np.ndarray
    image_wh: tuple[int, int]
    reason: str = ""

    def __post_init__(self):
        ids = np.asarray(self.ids, dtype=np.int64).reshape(-1)
        xy = np.asarray(self.xy, dtype=np.float64).reshape(-1, 2)  # accepts OpenCV 4.x (N, 1, 2) and 5.x (N, 2)
        if len(ids) != len(xy):
            raise ValueError(f"BoardDetection: {len(ids)} ids but {len(xy)} corner positions")
        order = np.argsort(ids, kind="stable")
        for name, arr in (("ids", ids[order]), ("xy", xy[order])):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "image_wh", (int(self.image_wh[0]), int(self.image_wh[1])))

    def __bool__(self) -> bool:
        return not self.reason and len(self.ids) > 0

    def __len__(self) -> int:
        return len(self.ids)

    @classmethod
    def failed(cls, image_wh, reason: str) -> "BoardDetection":
        """An empty detection that says why."""
        log.debug("no board detected: %s", reason)
        return cls(np.zeros(0, np.int64), np.zeros((0, 2)), image_wh, reason)


def as_gray(image: np.ndarray, name: str = "image") -> np.ndarray:
    """``(H, W)`` or ``(H, W, 3|4)`` uint8/float image -> ``(H, W)`` uint8 grayscale; InputError otherwise."""
    img = np.asarray(image)
    if img.ndim == 3 and img.shape[2] in (3, 4):
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY if img.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
    if img.ndim != 2 or min(img.shape) < 8:
        raise InputError(f"{name}: expected an (H, W) or (H, W, 3) image, got shape {np.asarray(image).shape}")
    if img.dtype != np.uint8:
        if not np.issubdtype(img.dtype, np.number):
            raise InputError(f"{name}: expected numeric pixels, got dtype {img.dtype}")
        img = np.clip(np.nan_to_num(img.astype(float)), 0, 255).astype(np.uint8)
    return img


@dataclass(frozen=True)
class Checkerboard:
    """A chessboard of ``(cols + 1) x (rows + 1)`` squares with ``cols x rows`` inner corners.

    Corner ids run row by row: id ``r * cols + c`` sits at board point ``((c + 1) s, (r + 1) s, 0)``.
    Its corner order is physically unique when one of ``cols``, ``rows`` is odd and the other even (a half turn
    swaps black and white): id 0 is then the corner next to the black corner square, in every camera, and such
    a board can calibrate a rig. Both odd or both even: the order is ambiguous under a half turn (see
    :mod:`capture.calibration.checkerboard_grid`); use a :class:`CharucoBoard` or an odd x even board for a rig.
    """

    cols: int
    rows: int
    square_m: float

    def __post_init__(self):
        if not (int(self.cols) == self.cols >= 2 and int(self.rows) == self.rows >= 2):
            raise InputError(f"Checkerboard: cols and rows are inner corners, at least 2 each; got "
                             f"{self.cols}x{self.rows}")
        if not self.square_m > 0:
            raise InputError(f"Checkerboard: square_m must be positive, got {self.square_m}")

    @property
    def squares(self) -> tuple[int, int]:
        """Squares across and down."""
        return self.cols + 1, self.rows + 1

    @cached_property
    def corners(self) -> np.ndarray:
        """``(cols * rows, 3)`` board coordinates of the inner corners, metres."""
        c, r = np.meshgrid(np.arange(self.cols), np.arange(self.rows))
        pts = np.stack([(c.ravel() + 1) * self.square_m, (r.ravel() + 1) * self.square_m, np.zeros(c.size)], 1)
        pts.setflags(write=False)
        return pts

    @property
    def n_corners(self) -> int:
        return self.cols * self.rows

    def render(self, px_per_square: int = 100, margin_squares: float = 1.0) -> np.ndarray:
        """The printable board: ``(H, W)`` uint8, black and white squares on a white margin.

        The top-left square is black. ``margin_squares`` of white surround the grid (detection needs it).
        """
        sx, sy = self.squares
        margin = int(round(margin_squares * px_per_square))
        y, x = np.mgrid[0:sy * px_per_square, 0:sx * px_per_square] // px_per_square
        grid = np.where((x + y) % 2 == 0, 0, 255).astype(np.uint8)
        return cv2.copyMakeBorder(grid, margin, margin, margin, margin, cv2.BORDER_CONSTANT, value=255)

    def detect(self, image: np.ndarray) -> BoardDetection:
        """Find all inner corners (a checkerboard is found whole or not at all); sub-pixel positions.

        OpenCV's detectors are tried in a fixed order and the first grid that passes
        :func:`~capture.calibration.checkerboard_grid.validate_grid` (inside the image, a plane, a checkerboard
        pattern) is kept, in canonical corner order; so the same image gives the same corners, whatever ran before.

        Args:
            image: ``(H, W)`` or ``(H, W, 3)`` image.

        Returns:
            A :class:`BoardDetection` with every corner, or a falsy one with the reason.
        """
        gray = as_gray(image)
        wh = (gray.shape[1], gray.shape[0])
        if gray.max() - gray.min() < 20:
            return BoardDetection.failed(wh, "image has no contrast (blank?)")
        reasons = []
        # A fixed order, each grid validated, so the result depends on the image alone. The sector-based detector
        # first; when it returns a wrong grid it is asked again (its first call in a process returned a wrong grid
        # on a demo image where every later call was right), then with other flags. The classic detector last.
        first = _sector(gray, self.size, cv2.CALIB_CB_EXHAUSTIVE)
        attempts = [lambda: first]
        if first is not None:
            attempts += [lambda: _sector(gray, self.size, cv2.CALIB_CB_EXHAUSTIVE),
                         lambda: _sector(gray, self.size, cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY),
                         lambda: _sector(gray, self.size, 0)]
        attempts.append(lambda: _classic(gray, self.size))
        for attempt in attempts:
            xy = attempt()
            if xy is None:
                continue
            xy = _refine(gray, np.asarray(xy, dtype=np.float64).reshape(-1, 2), self.cols)
            ordered, reason = validate_grid(gray, xy, self.cols, self.rows)
            if ordered is not None:
                return BoardDetection(np.arange(self.n_corners), ordered, wh)
            reasons.append(reason)
        if reasons:
            return BoardDetection.failed(wh, reasons[0])
        return BoardDetection.failed(wh, f"no {self.cols}x{self.rows} checkerboard found (partial view or wrong size?)")

    @property
    def size(self) -> tuple[int, int]:
        """OpenCV's pattern size: inner corners per row and per column."""
        return self.cols, self.rows

    @property
    def unambiguous(self) -> bool:
        """Whether the corner order is physically unique (odd x even inner corners), so cameras agree on ids."""
        return (self.cols + self.rows) % 2 == 1


def _sector(gray: np.ndarray, size: tuple[int, int], flags: int) -> np.ndarray | None:
    found, xy = cv2.findChessboardCornersSB(gray, size, flags=flags)
    return xy if found else None


def _classic(gray: np.ndarray, size: tuple[int, int]) -> np.ndarray | None:
    found, xy = cv2.findChessboardCorners(gray, size, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
    return xy if found else None


def _refine(gray: np.ndarray, xy: np.ndarray, cols: int) -> np.ndarray:
    """``cv2.cornerSubPix`` on the sector-based detector's corners, with a window a fifth of the corner spacing.

    ``findChessboardCornersSB`` alone is biased by up to a tenth of a pixel on blurred, tilted views (measured
    RMS 0.12 px against the true corners of rendered boards; 0.03 px after this refinement).
    """
    grid = xy.reshape(-1, cols, 2)
    spacing = np.linalg.norm(np.diff(grid, axis=1), axis=-1).min()
    half = int(np.clip(spacing / 5, 2, 11))
    refined = cv2.cornerSubPix(gray, xy.astype(np.float32).reshape(-1, 1, 2), (half, half), (-1, -1),
                               _SUBPIX_CRITERIA)
    return refined.reshape(-1, 2).astype(np.float64)


_DICTIONARIES = ("DICT_4X4_50", "DICT_4X4_100", "DICT_4X4_250", "DICT_4X4_1000", "DICT_5X5_50", "DICT_5X5_100",
                 "DICT_5X5_250", "DICT_5X5_1000", "DICT_6X6_50", "DICT_6X6_100", "DICT_6X6_250", "DICT_6X6_1000",
                 "DICT_7X7_50", "DICT_7X7_100", "DICT_7X7_250", "DICT_7X7_1000", "DICT_ARUCO_ORIGINAL",
                 "DICT_APRILTAG_36h11")


@dataclass(frozen=True)
class CharucoBoard:
    """A ChArUco board: ``squares_x x squares_y`` chessboard squares with ArUco markers in the white ones.

    Corner ids are OpenCV's: the ``(squares_x - 1) (squares_y - 1)`` inner corners row by row, id ``r * (sx - 1) + c``
    at board point ``((c + 1) s, (r + 1) s, 0)``. Markers identify corners, so partial views are fine.
    """

    squares_x: int
    squares_y: int
    square_m: float
    marker_m: float
    dictionary: str = "DICT_4X4_50"
    _cv: object = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self):
        if not (int(self.squares_x) == self.squares_x >= 3 and int(self.squares_y) == self.squares_y >= 3):
            raise InputError(f"CharucoBoard: at least 3x3 squares, got {self.squares_x}x{self.squares_y}")
        if not 0 < self.marker_m < self.square_m:
            raise InputError(f"CharucoBoard: need 0 < marker_m < square_m, got marker {self.marker_m} "
                             f"and square {self.square_m}")
        if self.dictionary not in _DICTIONARIES:
            raise InputError(f"CharucoBoard: unknown dictionary {self.dictionary!r}; known: {', '.join(_DICTIONARIES)}")
        from cv2 import aruco

        dictionary = aruco.getPredefinedDictionary(getattr(aruco, self.dictionary))
        n_markers = self.squares_x * self.squares_y // 2
        if n_markers > dictionary.bytesList.shape[0]:
            raise InputError(f"CharucoBoard: {n_markers} markers needed but {self.dictionary} has "
                             f"{dictionary.bytesList.shape[0]}; choose a larger dictionary")
        board = aruco.CharucoBoard((self.squares_x, self.squares_y), self.square_m, self.marker_m, dictionary)
        object.__setattr__(self, "_cv", board)

    @property
    def squares(self) -> tuple[int, int]:
        """Squares across and down."""
        return self.squares_x, self.squares_y

    @cached_property
    def corners(self) -> np.ndarray:
        """``(N, 3)`` board coordinates of the inner (ChArUco) corners, metres."""
        pts = np.asarray(self._cv.getChessboardCorners(), dtype=np.float64).reshape(-1, 3)
        pts.setflags(write=False)
        return pts

    @property
    def n_corners(self) -> int:
        return (self.squares_x - 1) * (self.squares_y - 1)

    def render(self, px_per_square: int = 100, margin_squares: float = 1.0) -> np.ndarray:
        """The printable board: ``(H, W)`` uint8 with ``margin_squares`` of white around the grid."""
        margin = int(round(margin_squares * px_per_square))
        size = (self.squares_x * px_per_square + 2 * margin, self.squares_y * px_per_square + 2 * margin)
        return self._cv.generateImage(size, marginSize=margin, borderBits=1)

    def detect(self, image: np.ndarray, min_detected: int = 4) -> BoardDetection:
        """Find the ChArUco corners visible in ``image``, sub-pixel.

        Args:
            image: ``(H, W)`` or ``(H, W, 3)`` image.
            min_detected: fewer corners than this (or collinear ones) is a failed detection (views a calibration
                uses need ``[calibrate] min_corners``, more).

        Returns:
            A :class:`BoardDetection` (ids ascending), or a falsy one with the reason.
        """
        from cv2 import aruco

        gray = as_gray(image)
        wh = (gray.shape[1], gray.shape[0])
        if gray.max() - gray.min() < 20:
            return BoardDetection.failed(wh, "image has no contrast (blank?)")
        corners, ids, _, marker_ids = aruco.CharucoDetector(self._cv).detectBoard(gray)
        if ids is None or len(ids) == 0:
            n_markers = 0 if marker_ids is None else len(marker_ids)
            return BoardDetection.failed(wh, f"no ChArUco corners found ({n_markers} markers of {self.dictionary})")
        ids = np.asarray(ids).reshape(-1)
        if np.any(ids >= self.n_corners):
            return BoardDetection.failed(wh, "corner ids beyond this board's size: a different (larger) board?")
        if len(ids) < min_detected:
            return BoardDetection.failed(wh, f"only {len(ids)} corners found, need {min_detected}")
        if self._cv.checkCharucoCornersCollinear(ids.reshape(-1, 1).astype(np.int32)):
            return BoardDetection.failed(wh, f"the {len(ids)} corners found are collinear")
        return BoardDetection(ids, np.asarray(corners, np.float64).reshape(-1, 2), wh)


Board = Checkerboard | CharucoBoard


def board_from_spec(kind: str, squares_x: int, squares_y: int, square_m: float, marker_m: float | None = None,
                    dictionary: str | None = None) -> Board:
    """A board from its description: ``kind`` is ``"charuco"`` or ``"checkerboard"``; sizes are in squares.

    A checkerboard of ``squares_x x squares_y`` squares has ``(squares_x - 1) x (squares_y - 1)`` inner corners.
    ChArUco: ``marker_m`` None is 0.75 ``square_m``; ``dictionary`` None is :class:`CharucoBoard`'s default.

    Raises:
        InputError: unknown kind or impossible sizes.
    """
    if kind == "charuco":
        extra = {} if dictionary is None else {"dictionary": dictionary}
        return CharucoBoard(squares_x, squares_y, square_m, marker_m or 0.75 * square_m, **extra)
    if kind == "checkerboard":
        return Checkerboard(squares_x - 1, squares_y - 1, square_m)
    raise InputError(f"board kind must be 'charuco' or 'checkerboard', got {kind!r}")

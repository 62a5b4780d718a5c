"""The ``[calibrate]`` config table: board images -> calibrated cameras."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from base.config import StageConfig
from base.errors import ConfigError
from base.losses import Loss


class CalibrateConfig(StageConfig):
    """The board, how views are read and filtered, and how the rig is adjusted."""

    board: Literal["charuco", "checkerboard"] = Field("charuco", description="board type: charuco or checkerboard")
    squares_x: int = Field(7, ge=3, le=100, description="board squares across (a checkerboard has one fewer inner "
                                                        "corner)")
    squares_y: int = Field(5, ge=3, le=100, description="board squares down")
    square_m: float = Field(0.1, gt=0.0, le=10.0, description="side of one square (m)")
    marker_m: float = Field(0.075, gt=0.0, le=10.0, description="side of a ChArUco marker (m); smaller than square_m")
    dictionary: str = Field("DICT_4X4_50", description="ArUco dictionary of the ChArUco markers")
    fisheye: bool = Field(False, description="OpenCV fisheye lens model (k1..k4) instead of pinhole (k1, k2, p1, "
                                             "p2, k3)")
    every_n_frames: int = Field(10, ge=1, description="use every n-th frame of a calibration video")
    min_corners: int = Field(8, ge=4, description="views with fewer detected corners are not used")
    view_outlier_factor: float = Field(3.0, ge=1.0, description="a view whose RMS exceeds this times the median "
                                                                "(and max_view_rms_px) is rejected if it still does "
                                                                "with the other views' fit")
    max_view_rms_px: float = Field(1.0, gt=0.0, description="views under this RMS are never rejected as outliers (px)")
    max_rms_px: float = Field(2.0, gt=0.0, description="a fit whose reprojection RMS exceeds this has failed (px)")
    min_focal_ratio: float = Field(0.1, gt=0.0, description="fx or fy below this share of the image's larger side "
                                                           "is implausible: the fit has failed")
    max_focal_ratio: float = Field(10.0, gt=0.0, description="fx or fy above this share of the image's larger side "
                                                             "is implausible: the fit has failed")
    max_focal_std_rel: float = Field(0.02, gt=0.0, description="a fit whose focal length standard deviation exceeds "
                                                               "this share of it has failed")
    fix_principal_point: bool = Field(False, description="fix the principal point at the image centre instead of "
                                                         "fitting it (when the views cannot constrain it)")
    min_span: float = Field(0.7, ge=0.0, le=1.0, description="warn when the corners span less of the image width or "
                                                             "height (0..1): principal point poorly constrained")
    max_principal_std_px: float = Field(5.0, gt=0.0, description="warn when the principal point's standard "
                                                                 "deviation exceeds this (px)")
    min_coverage: float = Field(0.3, ge=0.0, le=1.0, description="warn when corners cover less of the image (0..1)")
    parallel_deg: float = Field(10.0, ge=0.0, le=90.0, description="warn when every board view is within this angle "
                                                                   "of one orientation (deg)")
    loss: Loss = Field("soft_l1", description="robust loss of the bundle adjustment: linear, huber, soft_l1 or "
                       "cauchy")
    loss_scale_px: float = Field(1.0, gt=0.0, description="residual where the robust loss starts to flatten (px)")
    outlier_px: float = Field(3.0, gt=0.0, description="corners reprojecting further than this after the first "
                                                       "adjustment are dropped (px)")
    refine_intrinsics: bool = Field(False, description="also refine focal length, principal point and distortion in "
                                                       "the rig adjustment")
    intrinsics_prior_rel: float = Field(0.01, gt=0.0, description="drift guard: prior std of fx, fy, cx, cy as a "
                                                                  "share of fx")
    distortion_prior: float = Field(0.02, gt=0.0, description="drift guard: prior std of each distortion coefficient")
    floor_view: int | None = Field(None, ge=0, description="board view declared as the floor (origin, up axis); "
                                                           "unset: camera 0 is the world frame")
    ba_solver: Literal["schur", "scipy"] = Field("schur", description="bundle adjuster: schur (LM on the reduced "
                                                                      "camera system) or scipy (least_squares, LSMR)")
    max_iterations: int = Field(100, ge=1, description="most solver iterations per bundle adjustment pass")


def check_rig_board(conf: CalibrateConfig) -> None:
    """Refuse, before any detection, a board whose corner ids cameras cannot agree on (a rig needs them to).

    A ChArUco board names its corners by its markers; a checkerboard only when its inner corners are odd in
    one direction and even in the other (``squares_x + squares_y`` odd), so that a half turn swaps the colours.

    Raises:
        ConfigError: a checkerboard with both inner-corner counts odd or both even.
    """
    if conf.board == "checkerboard" and (conf.squares_x + conf.squares_y) % 2 == 0:
        cols, rows = conf.squares_x - 1, conf.squares_y - 1
        raise ConfigError(f"calibrate.board: a checkerboard of {conf.squares_x}x{conf.squares_y} squares "
                          f"({cols}x{rows} inner corners) looks the same after a half turn, so cameras cannot agree "
                          "on its corner ids; a rig needs odd x even inner corners (e.g. squares_x = 5, "
                          "squares_y = 8 for 4x7) or a ChArUco board")

"""The detect settings (``mitori detect``'s flags): footage -> 2D joint tracks per camera.

The one home of their defaults: the CLI's flags default to "not given" and library functions take the config
object (:class:`~capture.detect.blazepose.BlazePose`, :func:`~capture.detect.run.detect_footage`).
"""

from __future__ import annotations

from pydantic import Field

from base.config import StageConfig


class DetectConfig(StageConfig):
    """Which detector, which frames, how many people, and what is written beside the keypoints."""

    backend: str = Field("blazepose", description="pose detector: blazepose (shipped), or module:factory for your "
                                                  "own (see docs/detection.md)")
    start: int = Field(0, ge=0, description="first frame to detect (0-based frame number of the video)")
    stop: int | None = Field(None, ge=1, description="detect frames before this one (unset: to the end)")
    step: int = Field(1, ge=1, description="detect every step-th frame")
    fps: float | None = Field(None, gt=0.0, description="frame rate (Hz) overriding the video's own; needed for "
                                                        "image folders (unset there: 30, with a warning)")
    people: int = Field(1, ge=1, le=20, description="people kept per frame, each with a stable index over time")
    min_detection_score: float = Field(0.5, gt=0.0, lt=1.0, description="detector confidence (0..1) to start "
                                                                        "tracking a person")
    min_tracking_score: float = Field(0.5, gt=0.0, lt=1.0, description="pose confidence (0..1) under which a "
                                                                       "tracked person is lost and searched anew")
    fix_sides: bool = Field(True, description="undo the detector's left/right swaps by continuity over time")
    contact_sheet: bool = Field(True, description="write <stem>.png beside each keypoint file: sampled frames "
                                                  "with the skeleton, left green, right red")
    sheet_frames: int = Field(12, ge=1, le=100, description="frames sampled for the contact sheet")
    threads: int = Field(1, ge=1, le=64, description="CPU threads per model; inputs already run in parallel "
                                                     "processes")

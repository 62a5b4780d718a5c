"""The ``[run]`` and ``[inputs]`` config tables: where a session's files are and how the run is executed.

Paths are relative to the config file's folder (or absolute).
"""

from __future__ import annotations

from pydantic import Field

from base.config import NAME_PATTERN, StageConfig


class Trial(StageConfig):
    """One recorded trial: 2D keypoint tracks of every camera, triangulated into one motion."""

    name: str = Field(pattern=NAME_PATTERN, description="motion name in the teaching set")
    keypoints: str = Field(min_length=1, description="2D tracks file (.npz with xy, score, joint_names, "
                                                     "camera_names, fps)")


class InputsConfig(StageConfig):
    """The session's input files."""

    calibration: str = Field("", description="calibration TOML (Anipose/Pose2Sim) of the rig; when set, [inputs] "
                                             "boards is not used")
    boards: dict[str, list[str]] = Field(default_factory=dict, description="board footage per camera, calibrated by "
                                                                           "[calibrate]: {cam_0 = "
                                                                           "[\"boards/cam_0/\"], ...} (images, "
                                                                           "folders, globs or videos)")
    trials: list[Trial] = Field(default_factory=list, description="trials to triangulate, each becomes a motion")
    annotations: list[str] = Field(default_factory=list, description="broadcast annotation files (.json) to match")


class RunTable(StageConfig):
    """How the run executes."""

    out_dir: str = Field("mitori-out", min_length=1, description="outputs folder, relative to the config file")
    scheduler: str = Field("local", description="'local' worker processes, or a Dask scheduler address such as tcp://host:8786")
    workers: int = Field(2, ge=1, description="local worker processes for independent steps (trials, clips)")
    scheduler_timeout_s: float = Field(10.0, gt=0.0, description="how long to wait for the Dask scheduler to answer "
                                                                 "(s)")
    figures: bool = Field(True, description="write the match pictures (score curve, fitted axes, 3D pose) as PNG")

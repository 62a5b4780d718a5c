"""The ``[run]`` and ``[inputs]`` config tables: where a session's files are and how the run is executed.

Input paths are relative to the session folder (``[inputs] folder``, by default the config file's folder) or
absolute; ``~`` is the user's home. Every name that becomes part of a file name (cameras, trials, and the
stems of annotation files) is a plain file name: letters, digits, ``_ - .``, not starting with ``.``, so no
name can reach outside ``[run] out_dir``.
"""

from __future__ import annotations

import re
from pathlib import PurePath
from typing import Literal

from pydantic import Field, field_validator, model_validator

from base.config import StageConfig

#: A name that is used as (part of) a file name: no separators, no ``.``/``..``, no hidden files.
_FILE_NAME = re.compile(r"^[A-Za-z0-9_\-][A-Za-z0-9_.\-]*$")

#: The frame rate assumed for keypoint files that record none (OpenPose, COCO, DeepLabCut, CSV), with a warning.
ASSUMED_FPS = 30.0

#: What a camera's ``format`` may say; ``auto`` decides from the path (see docs/sessions.md).
SOURCE_FORMATS = ("auto", "video", "images", "openpose", "coco", "deeplabcut", "csv", "npz")


def check_file_name(value: str, what: str) -> str:
    """``value`` if it is a plain file name (see the module docstring); ValueError naming ``what`` otherwise."""
    if not isinstance(value, str) or not _FILE_NAME.match(value):
        raise ValueError(f"{what} {value!r} is not a plain name: use letters, digits, '_', '-' and '.', not "
                         "starting with '.' (it becomes a file name inside out_dir)")
    return value


def _check_layout(value: str) -> str:
    if value:
        from capture.keypoints.layouts import get_layout

        get_layout(value)  # ValueError naming the known layouts
    return value


class CameraInput(StageConfig):
    """One camera's input in a trial: footage to detect joints in, or a detector's keypoint output."""

    path: str = Field(min_length=1, description="a video, an image folder, an OpenPose JSON folder, a COCO/HALPE "
                                                ".json, a DeepLabCut .csv/.h5, or a plain .csv/.npz")
    format: Literal[SOURCE_FORMATS] = Field("auto", description="what path is: auto (by suffix and folder "
                                                                "contents), video, images, openpose, coco, "
                                                                "deeplabcut, csv or npz")
    layout: str = Field("", description="keypoint layout of OpenPose/COCO files (BODY_25, BODY_25B, COCO_17, "
                                        "HALPE_26, ...); empty: the trial's, else told apart by the data")
    fps: float | None = Field(None, gt=0.0, allow_inf_nan=False, description="frame rate (Hz); unset: the "
                                                                             "trial's, else the file's own, else "
                                                                             "30 with a warning")

    @field_validator("layout")
    @classmethod
    def _known_layout(cls, value: str) -> str:
        return _check_layout(value)


class Trial(StageConfig):
    """One recorded trial, triangulated into one motion: a tracks file of every camera, or a source per camera."""

    name: str = Field(description="motion name in the teaching set (a plain file name)")
    keypoints: str = Field("", description="one 2D tracks file of every camera (.npz with xy, score, joint_names, "
                                           "camera_names, fps); or give cameras")
    cameras: dict[str, CameraInput] = Field(default_factory=dict, description="per camera of the calibration: a "
                                                                              "path, or {path, format, layout, "
                                                                              "fps}")
    layout: str = Field("", description="keypoint layout of the cameras' OpenPose/COCO files; empty: told apart by "
                                        "the data where two layouts share a keypoint count")
    fps: float | None = Field(None, gt=0.0, allow_inf_nan=False, description="frame rate of every camera (Hz); "
                                                                             "unset: each file's own, else 30 "
                                                                             "with a warning")
    sync: bool = Field(False, description="find each camera's time offset from the motion ([sync]) before "
                                          "triangulating")

    @field_validator("name")
    @classmethod
    def _plain_name(cls, value: str) -> str:
        return check_file_name(value, "trial name")

    @field_validator("layout")
    @classmethod
    def _known_layout(cls, value: str) -> str:
        return _check_layout(value)

    @field_validator("cameras", mode="before")
    @classmethod
    def _paths_as_tables(cls, value):
        """``cam01 = "videos/cam01.mp4"`` is short for ``cam01 = {path = "videos/cam01.mp4"}``."""
        if isinstance(value, dict):
            value = {k: {"path": v} if isinstance(v, str) else v for k, v in value.items()}
            for key in value:
                check_file_name(key, "camera name")
        return value

    @model_validator(mode="after")
    def _one_kind(self):
        if bool(self.keypoints) == bool(self.cameras):
            raise ValueError(f"trial {self.name!r}: give either keypoints (one tracks .npz) or cameras (a source "
                             "per camera), not both or neither")
        if self.keypoints and (self.layout or self.fps is not None or self.sync):
            raise ValueError(f"trial {self.name!r}: layout, fps and sync go with cameras; a tracks .npz records "
                             "its own fps and joint names")
        return self


class InputsConfig(StageConfig):
    """The session's input files."""

    folder: str = Field("", description="the session folder every relative input path is read from (empty: the "
                                        "config file's folder)")
    calibration: str = Field("", description="calibration of the rig: Anipose/Pose2Sim TOML or Qualisys .qca; "
                                             "when set, [inputs] boards is not used")
    boards: dict[str, list[str]] = Field(default_factory=dict, description="board footage per camera, calibrated by "
                                                                           "[calibrate]: {cam_0 = "
                                                                           "[\"boards/cam_0/\"], ...} (images, "
                                                                           "folders, globs or videos)")
    trials: list[Trial] = Field(default_factory=list, description="trials to triangulate, each becomes a motion")
    annotations: list[str] = Field(default_factory=list, description="broadcast annotation files (.json) to match; "
                                                                     "their stems name the results, so unique")

    @field_validator("boards")
    @classmethod
    def _camera_names(cls, value):
        for key in value:
            check_file_name(key, "camera name")
        return value

    @field_validator("annotations")
    @classmethod
    def _unique_stems(cls, value):
        seen: dict[str, str] = {}
        for path in value:
            stem = PurePath(path).stem
            check_file_name(stem, f"annotation file {path!r}: its stem")
            if stem in seen:
                raise ValueError(f"{seen[stem]!r} and {path!r} would both write match/{stem}.json; rename one")
            seen[stem] = path
        return value


class RunTable(StageConfig):
    """How the run executes."""

    out_dir: str = Field("mitori-out", min_length=1, description="outputs folder, relative to the config file")
    scheduler: str = Field("local", description="'local' worker processes, or a Dask scheduler address such as tcp://host:8786")
    workers: int = Field(2, ge=1, description="local worker processes for independent steps (trials, clips)")
    scheduler_timeout_s: float = Field(10.0, gt=0.0, description="how long to wait for the Dask scheduler to answer "
                                                                 "(s)")
    figures: bool = Field(True, description="write the match pictures (score curve, fitted axes, 3D pose) as PNG")

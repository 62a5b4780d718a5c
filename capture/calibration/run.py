"""The calibration stage as the CLI runs it: board images on disk -> calibration TOML (+ report).

Inputs per camera are image files, directories of images (natural order: ``frame_2`` before ``frame_10``),
glob patterns or videos (sampled every ``every_n_frames``). Everything is computed before anything is
written, so a failure leaves no output behind.
"""

from __future__ import annotations

import glob
import logging
import os
from pathlib import Path

from base.errors import InputError
from capture.calibration.boards import Board, board_from_spec
from capture.calibration.config import CalibrateConfig, check_rig_board
from capture.calibration.intrinsics import calibrate_intrinsics
from capture.calibration.report import write_intrinsics_report, write_rig_report
from capture.calibration.rig import calibrate_rig
from capture.cameras.group import load_calibration
from capture.footage.image_files import IMAGE_SUFFIXES, natural_key
from capture.footage.video import VIDEO_SUFFIXES, is_video

log = logging.getLogger(__name__)


def board_from_config(conf: CalibrateConfig) -> Board:
    """The board that ``[calibrate]`` describes."""
    return board_from_spec(conf.board, conf.squares_x, conf.squares_y, conf.square_m, conf.marker_m, conf.dictionary)


def expand_sources(sources: list[str | os.PathLike]) -> list[Path]:
    """Image files, directories (their images, natural order), glob patterns and videos -> a list of paths.

    Raises:
        FileNotFoundError: a path that does not exist and matches nothing.
        InputError: a directory without images.
    """
    out: list[Path] = []
    for source in sources:
        path = Path(source)
        if path.is_dir():
            images = sorted((p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES + VIDEO_SUFFIXES),
                            key=lambda p: natural_key(p.name))
            if not images:
                raise InputError("directory holds no images or videos", path)
            out.extend(images)
        elif path.exists():
            out.append(path)
        elif any(ch in str(source) for ch in "*?["):
            matches = sorted((Path(p) for p in glob.glob(str(source))), key=lambda p: natural_key(p.name))
            if not matches:
                raise FileNotFoundError(f"{source}: no files match this pattern")
            out.extend(matches)
        else:
            raise FileNotFoundError(f"{path}: image or video not found")
    return out


def _metadata(conf: CalibrateConfig, rms_px: float) -> dict:
    return {"adjusted": True, "error": round(float(rms_px), 6),
            "calibrate": conf.model_dump(mode="json", exclude_none=True)}


def main_intrinsics(conf: CalibrateConfig, images: list, output: Path, name: str = "cam_0",
                    report_dir: Path | None = None) -> Path:
    """Calibrate one camera from board images; write a one-camera calibration TOML (and a report).

    Raises:
        FileNotFoundError, InputError: unreadable images; a fit that failed (the reason is the message; no
            calibration is written, the report, when asked for, says the fit failed).
    """
    board = board_from_config(conf)
    result = calibrate_intrinsics(expand_sources(images), board, conf, camera=name)
    if report_dir is not None:  # a failed fit's report says so ("ok": false and the reason)
        write_intrinsics_report(result, name, report_dir)
    if not result:
        raise InputError(f"camera {name}: intrinsics calibration failed: {result.reason}")
    result.camera(name).save(output, _metadata(conf, result.rms_px))
    log.info("wrote %s (RMS %.3f px)", output, result.rms_px)
    return Path(output)


def main_rig(conf: CalibrateConfig, cameras: dict[str, list], output: Path, report_dir: Path | None = None,
             intrinsics: Path | None = None) -> Path:
    """Calibrate a rig from synchronised board images per camera; write the calibration TOML (and a report).

    Raises:
        ConfigError: a board whose corner ids cameras cannot agree on (before anything is read).
        FileNotFoundError, InputError: see :func:`~capture.calibration.rig.calibrate_rig`.

    Args:
        conf: the ``[calibrate]`` settings.
        cameras: camera name -> its image/video sources (see :func:`expand_sources`), in view order.
        output: the calibration TOML to write.
        report_dir: where to write ``report.json`` and the PNGs (None: no report).
        intrinsics: a calibration TOML whose K and dist to use (None: calibrate them from the same views).
    """
    check_rig_board(conf)
    views = {name: _views(sources) for name, sources in cameras.items()}
    known = load_calibration(intrinsics) if intrinsics is not None else None
    return _write_rig(calibrate_rig(views, board_from_config(conf), known, conf), conf, output, report_dir)


def _views(sources: list) -> list[Path] | Path:
    """One camera's views: its image paths, or its single video."""
    paths = expand_sources(sources)
    return paths[0] if len(paths) == 1 and is_video(paths[0]) else paths


def _write_rig(result, conf: CalibrateConfig, output: Path, report_dir: Path | None) -> Path:
    """Save a rig result's calibration TOML (and report)."""
    result.cameras.save(output, _metadata(conf, result.rms_px))
    if report_dir is not None:
        write_rig_report(result, report_dir)
    log.info("wrote %s (RMS %.3f px)", output, result.rms_px)
    return Path(output)


def main_detect(conf: CalibrateConfig, sources: list, output: Path) -> Path:
    """Detect the ``[calibrate]`` board in one camera's views (images, folders, globs or a video); write the
    detections (see :mod:`capture.calibration.board_detections`) for :func:`main_rig_detections`."""
    from capture.calibration.board_detections import save_detections
    from capture.calibration.intrinsics import detect_views

    detections, labels = detect_views(_views(sources), board_from_config(conf), conf.every_n_frames)
    save_detections(detections, labels, output)
    return Path(output)


def main_rig_detections(conf: CalibrateConfig, detections: dict[str, Path], output: Path,
                        report_dir: Path | None = None) -> Path:
    """:func:`main_rig` from per-camera detection files written by :func:`main_detect`."""
    from capture.calibration.board_detections import load_detections

    check_rig_board(conf)
    result = calibrate_rig({name: load_detections(path) for name, path in detections.items()},
                           board_from_config(conf), None, conf)
    return _write_rig(result, conf, output, report_dir)

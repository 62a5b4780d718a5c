"""``mitori detect``: outputs the keypoint readers take, same bits every run, one clear error per bad input."""

from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from base.joints import COCO17
from capture.keypoints import read_detections
from mitori.cli import main

FRAMES = Path(__file__).resolve().parents[1] / "data" / "pose2sim_demo_frames"


def spot_video(path, frames=12, fps=30.0):
    """A dark MJPG video with a bright 3x3 spot moving 4 px right per frame from (10, 20)."""
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (80, 60))
    for k in range(frames):
        image = np.zeros((60, 80, 3), np.uint8)
        image[19:22, 9 + 4 * k:12 + 4 * k] = 255
        writer.write(image)
    writer.release()
    return path


@pytest.fixture(scope="module")
def demo_folder(tmp_path_factory):
    """The four vendored frames as one folder: cam03 and cam04 (544 wide) cropped to cam01's 540, losslessly."""
    folder = tmp_path_factory.mktemp("frames") / "demo"
    folder.mkdir()
    for image in sorted(FRAMES.glob("*.jpg")):
        cv2.imwrite(str(folder / f"{image.stem}.png"), cv2.imread(str(image))[:, :540])
    return folder


def test_an_image_folder_end_to_end(demo_folder, tmp_path, capsys):
    pytest.importorskip("ai_edge_litert")
    assert main(["detect", str(demo_folder), "-o", str(tmp_path / "a"), "--fps", "60"]) == 0
    out = capsys.readouterr().out
    assert "a person in 4/4 frames (100.0%)" in out and "60 fps (argument)" in out
    det = read_detections(tmp_path / "a" / "demo.npz")            # the reader mitori triangulate uses
    assert det.joint_names[:17] == COCO17 and det.frames.tolist() == [0, 1, 2, 3]
    assert np.isfinite(det.xy).all() and (det.xy[..., 0] < 545).all() and (det.xy[..., 1] < 961).all()
    with np.load(tmp_path / "a" / "demo.npz") as npz:
        assert npz["fps"] == 60.0 and npz["timestamps_s"].tolist() == [0, 1 / 60, 2 / 60, 3 / 60]
        assert npz["image_wh"].tolist() == [540, 960] and str(npz["detector"]) == "blazepose_full"
        assert str(npz["source"]) == "demo"
    sheet = cv2.imread(str(tmp_path / "a" / "demo.png"))
    assert sheet.shape == (32 + 400, 4 * 225, 3)                  # a title band, 4 tiles of 225 x 400 in a row
    # the same input gives the same bits (into another folder, later)
    assert main(["detect", str(demo_folder), "-o", str(tmp_path / "b"), "--fps", "60", "--no-contact-sheet"]) == 0
    assert (tmp_path / "a" / "demo.npz").read_bytes() == (tmp_path / "b" / "demo.npz").read_bytes()
    assert not (tmp_path / "b" / "demo.png").exists()


def test_parallel_processes_give_the_same_bits(tmp_path):
    pytest.importorskip("ai_edge_litert")
    inputs = []
    halves = (("left", ["cam01_0040.jpg", "cam02_0050.jpg"]), ("right", ["cam03_0040.jpg", "cam04_0040.jpg"]))
    for name, files in halves:
        (tmp_path / name).mkdir()
        for f in files:
            shutil.copy(FRAMES / f, tmp_path / name / f)
        inputs.append(str(tmp_path / name))
    common = ["--fps", "60", "--no-contact-sheet"]
    assert main(["detect", *inputs, "-o", str(tmp_path / "one"), "-j", "1", *common]) == 0
    assert main(["detect", *inputs, "-o", str(tmp_path / "two"), "-j", "2", *common]) == 0
    for name in ("left", "right"):
        assert (tmp_path / "one" / f"{name}.npz").read_bytes() == (tmp_path / "two" / f"{name}.npz").read_bytes()


def test_your_own_backend_and_a_frame_range(tmp_path):
    video = spot_video(tmp_path / "spot.avi")
    assert main(["detect", str(video), "-o", str(tmp_path / "out"), "--backend", "fake_pose:bright_spot",
                 "--start", "2", "--stop", "11", "--step", "3"]) == 0
    det = read_detections(tmp_path / "out" / "spot.npz")
    assert det.frames.tolist() == [2, 5, 8]
    np.testing.assert_allclose(det.xy[:, 0, 0, :], [[10 + 4 * k, 20 - 10] for k in (2, 5, 8)], atol=1.0)  # the nose
    with np.load(tmp_path / "out" / "spot.npz") as npz:
        np.testing.assert_allclose(npz["timestamps_s"], [2 / 30, 5 / 30, 8 / 30], atol=1e-9)
        assert npz["xy"].shape == (3, 5, 2) and str(npz["detector"]) == "bright_spot"


def test_nobody_found_is_warned(tmp_path, capsys, caplog):
    pytest.importorskip("ai_edge_litert")
    video = spot_video(tmp_path / "dark.avi", frames=3)
    assert main(["detect", str(video), "-o", str(tmp_path), "--no-contact-sheet"]) == 0
    assert "a person in 0/3 frames (0.0%)" in capsys.readouterr().out
    assert "a person was found in only 0 of 3 frames" in caplog.text
    with np.load(tmp_path / "dark.npz") as npz:
        assert np.isnan(npz["xy"]).all() and (npz["score"] == 0).all()


def test_several_people_keep_an_axis(tmp_path):
    video = spot_video(tmp_path / "spot.avi", frames=3)
    assert main(["detect", str(video), "-o", str(tmp_path), "--backend", "fake_pose:bright_spot",
                 "--people", "2", "--no-contact-sheet"]) == 0
    with np.load(tmp_path / "spot.npz") as npz:
        assert npz["xy"].shape == (3, 2, 5, 2) and np.isnan(npz["xy"][:, 1]).all()
    assert read_detections(tmp_path / "spot.npz").xy.shape == (3, 2, 5, 2)


@pytest.mark.parametrize("backend, message", [("fake_pose:not_a_backend", "returned object, which lacks"),
                                              ("no_such_module:f", "cannot be loaded"),
                                              ("yolo", "expected 'blazepose' or 'module:factory'")])
def test_bad_backends_exit_2(tmp_path, capsys, backend, message):
    video = spot_video(tmp_path / "spot.avi", frames=2)
    assert main(["detect", str(video), "-o", str(tmp_path / "out"), "--backend", backend]) == 2
    assert message in capsys.readouterr().err


def _fails(args, code, message, capsys):
    assert main(["detect", *map(str, args)]) == code
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    return err


def test_a_missing_input(tmp_path, capsys):
    _fails([tmp_path / "cam01.mp4", "-o", tmp_path / "out"], 1, "cam01.mp4: video file or image folder not found",
           capsys)
    assert not (tmp_path / "out").exists()


def test_not_a_video(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("frame,x\n")
    video = spot_video(tmp_path / "good.avi", frames=2)
    _fails([video, tmp_path / "notes.txt", "-o", tmp_path / "out"], 1, "notes.txt: not a readable video", capsys)
    assert not (tmp_path / "out").exists()              # checked before any work: nothing written for good.avi


def test_a_truncated_video(tmp_path, capsys):
    whole = spot_video(tmp_path / "whole.avi", frames=30).read_bytes()
    (tmp_path / "cut.avi").write_bytes(whole[: len(whole) // 2])
    _fails([tmp_path / "cut.avi", "-o", tmp_path / "out", "--backend", "fake_pose:bright_spot"], 1,
           "cut.avi: truncated or damaged", capsys)
    assert not list((tmp_path / "out").glob("*"))


def test_the_output_folder_is_a_file(tmp_path, capsys):
    video = spot_video(tmp_path / "spot.avi", frames=2)
    (tmp_path / "out").write_text("")
    _fails([video, "-o", tmp_path / "out"], 2, "the output folder is a file", capsys)


def test_duplicate_stems(tmp_path, capsys):
    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
        spot_video(tmp_path / sub / "cam01.avi", frames=2)
    _fails([tmp_path / "a" / "cam01.avi", tmp_path / "b" / "cam01.avi", "-o", tmp_path / "out"], 2,
           "would both write", capsys)


@pytest.mark.parametrize("flags, message", [(["--start", "5", "--stop", "5"], "--stop (5) must be after --start (5)"),
                                            (["--people", "0"], "--people"), (["--step", "0"], "--step"),
                                            (["--fps", "-1"], "--fps"), (["-j", "0"], "--jobs")])
def test_bad_flags_exit_2(tmp_path, capsys, flags, message):
    video = spot_video(tmp_path / "spot.avi", frames=2)
    _fails([video, "-o", tmp_path / "out", *flags], 2, message, capsys)


def test_flags_left_out_are_the_schema_defaults():
    from capture.detect.config import DetectConfig
    from mitori.cli import build_parser
    from mitori.commands.detect import settings

    assert settings(build_parser().parse_args(["detect", "cam01.mp4", "-o", "out"])) == DetectConfig()
    given = settings(build_parser().parse_args(["detect", "cam01.mp4", "-o", "out", "--people", "2", "--step", "3",
                                                "--no-contact-sheet", "--threads", "2"]))
    assert given == DetectConfig(people=2, step=3, contact_sheet=False, threads=2)


def test_help(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["detect", "--help"])
    assert exc.value.code == 0 and "VIDEO_OR_FOLDER" in capsys.readouterr().out

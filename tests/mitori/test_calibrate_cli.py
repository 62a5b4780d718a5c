"""``mitori calibrate``: known answers from rendered board images on disk, reports, and one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from capture.calibration.boards import CharucoBoard
from capture.calibration.camera_errors import camera_errors
from capture.cameras.group import CameraGroup
from mitori.cli import main
from mitori.commands.calibrate import board_overrides
from mitori.synthetic.board_views import intrinsic_board_poses, pixel_rays, render_board, render_charuco_views
from mitori.synthetic.camera_rigs import ring_rig

BOARD = CharucoBoard(7, 5, 0.04, 0.03)
BOARD_ARG = "charuco:7x5:0.04:0.03"
RIG_BOARD = CharucoBoard(8, 6, 0.12, 0.09)


def _write(images, folder):
    folder.mkdir(parents=True, exist_ok=True)
    for k, image in enumerate(images):
        cv2.imwrite(str(folder / f"view_{k}.png"), image)
    return folder


@pytest.fixture(scope="module")
def camera():
    return ring_rig(2, image_wh=(640, 480), focal_px=560, k1=-0.2, seed=2).subset([0])


@pytest.fixture(scope="module")
def board_images(camera, tmp_path_factory):
    rays = pixel_rays(camera)
    poses = intrinsic_board_poses(camera, BOARD, 12, seed=21)
    images = [render_board(camera, BOARD, p, rays=rays, blur_px=0.7, noise=2.0, rng=np.random.default_rng(k))
              for k, p in enumerate(poses)]
    return _write(images, tmp_path_factory.mktemp("intrinsics") / "cam")


def test_intrinsics_known_answer_and_report(camera, board_images, tmp_path):
    # 12 views of 640 x 480: measured focal error 0.05 %, principal point 0.6 px
    out = tmp_path / "cam.toml"
    assert main(["calibrate", "intrinsics", str(board_images), "--board", BOARD_ARG, "-o", str(out),
                 "--report", str(tmp_path / "report"), "--name", "left"]) == 0
    cams = CameraGroup.load(out)
    assert cams.names == ("left",)
    assert abs(cams.K[0, 0, 0] / camera.K[0, 0, 0] - 1) < 2e-3
    assert np.linalg.norm(cams.K[0, :2, 2] - camera.K[0, :2, 2]) < 2.0
    report = json.loads((tmp_path / "report" / "report.json").read_text())
    assert report["left"]["views_used"] == 12 and report["left"]["ok"]
    assert (tmp_path / "report" / "coverage_left.png").stat().st_size > 1000


def test_rig_known_answer_report_and_determinism(tmp_path):
    # 6 cameras, 30 rendered views each (blur, noise), known intrinsics from a TOML (a lab calibrates each
    # camera's intrinsics first: these rig views cover a quarter of the image, too little for them).
    # Measured: rotation 0.043 deg, centre 2.0 mm relative to camera 0, RMS 0.12 px, 5-9 views per camera.
    rig = ring_rig(6, radius_m=2.5, image_wh=(800, 600), focal_px=650, seed=3)
    views = render_charuco_views(rig, RIG_BOARD, 30, seed=4, floor_view=False, radius_m=0.6)
    rig.save(tmp_path / "intrinsics.toml")
    args = ["calibrate", "rig", "--board", "charuco:8x6:0.12:0.09", "--intrinsics", str(tmp_path / "intrinsics.toml")]
    for name, images in views.images.items():
        args += ["--camera", f"{name}={_write(images, tmp_path / name)}"]
    assert main(args + ["-o", str(tmp_path / "rig.toml"), "--report", str(tmp_path / "report")]) == 0
    cams = CameraGroup.load(tmp_path / "rig.toml")
    err = camera_errors(cams, rig, frame="first_camera")
    assert err.rotation_deg.max() < 0.1 and err.center_mm.max() < 5.0
    report = json.loads((tmp_path / "report" / "report.json").read_text())
    assert [c["name"] for c in report["cameras"]] == list(rig.names)
    assert all(c["views_used"] >= 4 and c["rms_px"] < 0.5 for c in report["cameras"])
    for name in ("rig.png", "coverage_cam_0.png", "coverage_cam_3.png"):
        assert (tmp_path / "report" / name).stat().st_size > 1000
    assert main(args + ["-o", str(tmp_path / "again.toml")]) == 0
    assert (tmp_path / "again.toml").read_bytes() == (tmp_path / "rig.toml").read_bytes()


def _bad_inputs(board_images, tmp_path):
    first = sorted(board_images.iterdir())[0]
    (tmp_path / "empty.png").write_bytes(b"")
    (tmp_path / "text.png").write_text("hello")
    (tmp_path / "cut.png").write_bytes(first.read_bytes()[:300])
    (tmp_path / "fake.mp4").write_text("not a video")
    cv2.imwrite(str(tmp_path / "small.png"), cv2.imread(str(first))[:200, :300])
    return first, [
        ("empty.png", 1, "image file is empty"), ("text.png", 1, "not a readable image"),
        ("cut.png", 1, "not a readable image"), ("fake.mp4", 1, "not a readable video"),
        ("small.png", 1, "is 300x200 but"), ("missing.png", 1, "missing.png"),
    ]


def test_bad_inputs_one_line_each(board_images, tmp_path, capsys):
    first, cases = _bad_inputs(board_images, tmp_path)
    for name, code, needle in cases:
        out = tmp_path / f"{name}.toml"
        rc = main(["calibrate", "intrinsics", str(first), str(tmp_path / name), "--board", BOARD_ARG, "-o", str(out)])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == code and len(err) == 1 and needle in err[0] and name in err[0], (name, err)
        assert not out.exists()


def test_bad_board_and_camera_arguments(board_images, tmp_path, capsys):
    assert main(["calibrate", "intrinsics", str(board_images), "--board", "charuco:7by5", "-o",
                 str(tmp_path / "x.toml")]) == 2
    assert "--board 'charuco:7by5'" in capsys.readouterr().err
    assert main(["calibrate", "rig", "--camera", "nameless", "-o", str(tmp_path / "x.toml")]) == 2
    assert "NAME=PATH" in capsys.readouterr().err
    # 8 x 6 squares: 7 x 5 inner corners, the same after a half turn: refused as a config error before reading
    assert main(["calibrate", "rig", "--camera", f"a={board_images}", "--board", "checkerboard:8x6:0.03",
                 "-o", str(tmp_path / "x.toml")]) == 2
    assert "ChArUco" in capsys.readouterr().err
    assert not (tmp_path / "x.toml").exists()
    assert board_overrides("checkerboard:10x7:0.025") == [
        "calibrate.board=checkerboard", "calibrate.squares_x=10", "calibrate.squares_y=7", "calibrate.square_m=0.025"]


def test_failed_fit_and_subprocess_error_is_clean(board_images, tmp_path):
    # one view is too few: a failed fit, reported as one line, exit 1, no traceback, nothing written
    first = sorted(board_images.iterdir())[0]
    out = tmp_path / "one.toml"
    proc = subprocess.run([sys.executable, "-m", "mitori", "calibrate", "intrinsics", str(first), "--board",
                           BOARD_ARG, "-o", str(out)], capture_output=True, text=True)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 1 and len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert "usable views" in lines[0] and not out.exists()
    proc = subprocess.run([sys.executable, "-m", "mitori", "calibrate", "intrinsics", str(tmp_path / "x.mp4"),
                           "-o", str(out)], capture_output=True, text=True)
    assert proc.returncode == 1 and len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("squares", [(8, 6), (5, 5)])
def test_ambiguous_checkerboard_refused_by_dry_run(board_images, tmp_path, capsys, squares):
    # a rig from a board that looks the same after a half turn: refused by --dry-run, before any detection
    (tmp_path / "s.toml").write_text(
        f'[run]\nout_dir = "out"\n\n[inputs]\nboards = {{ a = ["{board_images}"], b = ["{board_images}"] }}\n\n'
        '[[inputs.trials]]\nname = "t"\nkeypoints = "t.npz"\n\n'
        f'[calibrate]\nboard = "checkerboard"\nsquares_x = {squares[0]}\nsquares_y = {squares[1]}\n')
    assert main(["run", str(tmp_path / "s.toml"), "--dry-run"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "half turn" in err[0] and "calibrate.board" in err[0]
    assert not (tmp_path / "out").exists()


def test_a_fit_failing_its_checks_is_failed(board_images, tmp_path, capsys):
    # the same good views, held to an RMS they cannot meet: exit 1, one error line, no TOML, report says failed
    out, report = tmp_path / "cam.toml", tmp_path / "report"
    assert main(["calibrate", "intrinsics", str(board_images), "--board", BOARD_ARG, "-o", str(out), "--report",
                 str(report), "--set", "calibrate.max_rms_px=0.001"]) == 1
    errors = [line for line in capsys.readouterr().err.splitlines() if line.startswith("mitori: error")]
    assert len(errors) == 1 and "intrinsics calibration failed" in errors[0] and "max_rms_px" in errors[0]
    assert not out.exists()
    numbers = json.loads((report / "report.json").read_text())["cam_0"]
    assert numbers["ok"] is False and "RMS" in numbers["reason"] and numbers["K"] is None

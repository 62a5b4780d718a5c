"""``mitori annotate`` and ``mitori view`` on the command line, and the frame adapter (video, folder, image)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import urllib.request

import cv2
import numpy as np
import pytest

from base.errors import InputError
from mitori.cli import main
from mitori.web.app import view_app
from mitori.web.frames import open_clip


def test_detect_without_the_detector_says_what_to_install(scene, capsys, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "ai_edge_litert" else real(name, *a))
    assert main(["annotate", str(scene[0] / "frames"), "--detect", "--no-browser"]) == 2
    err = capsys.readouterr().err
    assert "(ai-edge-litert), which is not installed: pip install 'mitori[detect]'" in err and "Traceback" not in err


def _file(name, data):
    def make(root):
        (root / name).write_bytes(data)
        return root / name
    return make


def _empty_folder(root):
    (root / "empty").mkdir()
    return root / "empty"


@pytest.mark.parametrize("make,message", [
    (lambda p: p / "missing.mp4", "clip not found"), (_empty_folder, "no image files"),
    (_file("x.mp4", b"not a video"), "not a readable video"), (_file("x.png", b""), "image file is empty"),
    (_file("y.png", b"\x89PNG garbage"), "not a readable image"),
    (_file("notes.txt", b"hi"), "not a clip"),
])
def test_bad_clips_are_one_line_errors(tmp_path, capsys, make, message):
    assert main(["annotate", str(make(tmp_path)), "--no-browser"]) == 1
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_an_invalid_existing_annotation_file_is_refused_untouched(scene, tmp_path, capsys):
    out = tmp_path / "notes.json"
    out.write_text('{"image_size": [1920, 1080], "fps": 60, "frames": [{"frame": 0, "points": {"nose": [1, 2]}}]}')
    before = out.read_bytes()
    assert main(["annotate", str(scene[0] / "frames"), "-o", str(out), "--no-browser"]) == 1
    assert "unknown joint 'nose'" in capsys.readouterr().err and out.read_bytes() == before


def test_view_refuses_a_file_that_is_not_a_result(tmp_path, capsys):
    bad = tmp_path / "r.json"
    bad.write_text(json.dumps({"frames": "x"}))
    assert main(["view", str(bad), "--no-browser"]) == 1
    assert "not a results file" in capsys.readouterr().err
    assert main(["view", str(tmp_path / "none.json"), "--no-browser"]) == 1


def test_view_reads_a_version_1_results_file_under_version_2_names(tmp_path):
    v1 = {"frames": [{"clip": "a", "frame": 3, "ok": True, "motion": "m", "teaching_frame": 9, "e": [1.0, None],
                      "e_w": [1.5, None], "runner_up": {"motion": "m", "frame": 7, "ratio": 2.0}}]}
    (tmp_path / "r1.json").write_text(json.dumps(v1))
    assert view_app(tmp_path / "r1.json", None).result["frames"] == [
        {"clip": "a", "query_frame": 3, "ok": True, "motion": "m", "teaching_frame": 9, "scores": [1.0, None],
         "smoothed_scores": [1.5, None], "runner_up": {"motion": "m", "teaching_frame": 7, "ratio": 2.0}}]


@pytest.mark.parametrize("doc,message", [
    ({"format": "mitori.match_results", "format_version": 3, "frames": [{"query_frame": 0}]}, "version 3 is newer"),
    ({"format": "mitori.match_results", "format_version": 2, "frames": [{"frame": 0}]}, "'query_frame'"),
    ({"format": "other", "frames": [{"query_frame": 0}]}, "format 'other'"),
])
def test_view_refuses_other_formats_and_versions(tmp_path, capsys, doc, message):
    (tmp_path / "r.json").write_text(json.dumps(doc))
    assert main(["view", str(tmp_path / "r.json"), "--no-browser"]) == 1
    err = capsys.readouterr().err
    assert message in err and "r.json" in err and "Traceback" not in err


def _launch(args, tmp_path):
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "mitori", *args, "--no-browser"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path)
    lines = [proc.stdout.readline() for _ in range(2)]
    url = next(line.split()[1] for line in lines if line.startswith("open "))
    return proc, url


def test_annotate_serves_the_clip_until_interrupted(scene, tmp_path):
    proc, url = _launch(["annotate", str(scene[0] / "frames"), "-o", str(tmp_path / "n.json"), "--fps", "50",
                         "--host", "0.0.0.0"], tmp_path)
    try:
        assert url.startswith("http://0.0.0.0:")
        local = url.replace("0.0.0.0", "127.0.0.1").replace("/?", "/api/state?")
        state = json.loads(urllib.request.urlopen(local, timeout=10).read())
        assert state["clip"]["frame_count"] == 3 and state["annotations"]["fps"] == 50.0
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=20)
    assert proc.returncode == 0 and "warning: serving on 0.0.0.0" in err and "Traceback" not in err
    assert not (tmp_path / "n.json").exists()          # nothing clicked, nothing written


def test_images_without_a_frame_rate_say_so(scene, tmp_path):
    proc, url = _launch(["annotate", str(scene[0] / "frames"), "-o", str(tmp_path / "n.json")], tmp_path)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=20)
    assert "a folder of images records no frame rate; assuming 30 fps" in err and "127.0.0.1" in url


def test_a_video_reads_every_frame_by_index(tmp_path):
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25, (64, 48))
    for i in range(12):
        writer.write(np.full((48, 64, 3), 20 * i, np.uint8))
    writer.release()
    clip = open_clip(path)
    assert (clip.kind, clip.frame_count, clip.size_wh, clip.fps) == ("video", 12, (64, 48), 25.0)
    sequential = [clip.image(i) for i in range(12)]
    for i in (7, 2, 11, 0, 5):                                  # jumps seek; the frame is the same
        np.testing.assert_array_equal(clip.image(i), sequential[i])
    # MJPG of flat grey: each frame decodes within 2 grey levels of the level written (measured 0-1)
    assert all(abs(float(f.mean()) - 20 * i) < 2 for i, f in enumerate(sequential))
    with pytest.raises(InputError, match="outside the clip"):
        clip.image(12)


def test_a_folder_is_in_natural_order_and_one_size(tmp_path):
    for n in (10, 2, 1):
        cv2.imwrite(str(tmp_path / f"f{n}.png"), np.full((8, 10, 3), n, np.uint8))
    clip = open_clip(tmp_path)
    assert [clip.image_path(i).name for i in range(3)] == ["f1.png", "f2.png", "f10.png"]
    assert clip.image(2)[0, 0, 0] == 10 and (clip.fps, clip.fps_source) == (30.0, "default")
    cv2.imwrite(str(tmp_path / "f3.png"), np.zeros((9, 10, 3), np.uint8))
    with pytest.raises(InputError, match="all frames must have one size"):
        open_clip(tmp_path).image(2)
    one = open_clip(tmp_path / "f2.png")
    assert (one.kind, one.frame_count) == ("image", 1)

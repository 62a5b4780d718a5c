"""Image folders as footage: natural order, sizes, unreadable files, the frame rate they lack."""

from __future__ import annotations

import logging

import cv2
import numpy as np
import pytest

from base.errors import InputError
from capture.footage import natural_key, open_footage


def write_folder(folder, names, size=(40, 30)):
    folder.mkdir(parents=True, exist_ok=True)
    for k, name in enumerate(names):
        cv2.imwrite(str(folder / name), np.full((size[1], size[0], 3), 10 * k, np.uint8))
    return folder


def test_natural_order():
    names = ["img_10.png", "img_2.png", "IMG_1.png", "img_2b.png", "img_02.png"]
    # equal numbers (02, 2) fall back to the text, so the order is still total
    assert sorted(names, key=natural_key) == ["IMG_1.png", "img_02.png", "img_2.png", "img_2b.png", "img_10.png"]


def test_frames_in_natural_order_with_range_and_fps(tmp_path):
    # written in order 0..11 under names whose string order would be 0, 1, 10, 11, 2, ...
    folder = write_folder(tmp_path / "cam", [f"frame_{k}.png" for k in range(12)])
    (folder / "notes.txt").write_text("not an image")
    footage = open_footage(folder, start=1, step=5, fps=50.0)
    assert footage.kind == "images" and footage.source_frame_count == 12 and footage.size_wh == (40, 30)
    assert footage.frame_indices.tolist() == [1, 6, 11]
    np.testing.assert_allclose(footage.timestamps_s, [0.02, 0.12, 0.22])
    assert [(n, int(img[0, 0, 0])) for n, img in footage] == [(1, 10), (6, 60), (11, 110)]


def test_a_missing_frame_rate_is_warned_and_30_assumed(tmp_path, caplog):
    folder = write_folder(tmp_path / "cam", ["a.png", "b.png"])
    with caplog.at_level(logging.WARNING):
        footage = open_footage(folder)
    assert footage.fps == 30.0 and footage.fps_source == "default"
    assert "records no frame rate; assuming 30 fps" in caplog.text


def test_an_image_of_another_size_is_an_error_naming_it(tmp_path):
    folder = write_folder(tmp_path / "cam", ["1.png", "2.png"])
    cv2.imwrite(str(folder / "3.png"), np.zeros((31, 40, 3), np.uint8))
    footage = open_footage(folder, fps=30.0)
    with pytest.raises(InputError, match=r"3.png: image is 40x31 but 1.png is 40x30"):
        list(footage)


def test_an_unreadable_image_is_an_error_naming_it(tmp_path):
    folder = write_folder(tmp_path / "cam", ["1.png"])
    (folder / "2.jpg").write_bytes(b"\xff\xd8 not really a jpeg")
    with pytest.raises(InputError, match=r"2.jpg: not a readable image"):
        list(open_footage(folder, fps=30.0))


def test_a_folder_without_images(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="empty: no image files"):
        open_footage(tmp_path / "empty")


def test_one_image_is_footage_of_one_frame(tmp_path, caplog):
    folder = write_folder(tmp_path / "cam", ["a.png", "b.png"])
    with caplog.at_level(logging.WARNING):
        footage = open_footage(folder / "b.png")
    assert (footage.kind, footage.frame_count, footage.image_files) == ("images", 1, (folder / "b.png",))
    assert int(footage.read(0)[0, 0, 0]) == 10 and "an image records no frame rate" in caplog.text
    assert open_footage(folder, fps=30.0).image_files == (folder / "a.png", folder / "b.png")
    assert [int(img[0, 0, 0]) for _, img in open_footage(folder, fps=30.0).twin()] == [0, 10]

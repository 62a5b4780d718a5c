"""Video files: exact frame counts, ranges and stride, container timestamps, random access, broken files."""

from __future__ import annotations

import logging

import cv2
import numpy as np
import pytest

from base.errors import InputError
from capture.footage import open_footage
from capture.footage import video as video_module

W, H = 64, 48


def frame_image(k: int) -> np.ndarray:
    """A frame that encodes its number in 16-level steps of two channels (robust to compression)."""
    image = np.zeros((H, W, 3), np.uint8)
    image[..., 0], image[..., 1] = 16 * (k // 16) + 8, 16 * (k % 16) + 8
    return image


def frame_value(image: np.ndarray) -> int:
    """The frame number :func:`frame_image` encoded."""
    b, g = (int(np.median(image[..., c])) // 16 for c in (0, 1))
    return 16 * b + g


def write_video(path, frames: int, fps: float = 25.0, fourcc: str = "MJPG"):
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), fps, (W, H))
    assert writer.isOpened(), f"this OpenCV cannot write {fourcc}"
    for k in range(frames):
        writer.write(frame_image(k))
    writer.release()
    return path


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    """120 frames at 25 fps: more than GRAB_AHEAD, so far jumps seek."""
    return write_video(tmp_path_factory.mktemp("video") / "clip.avi", 120)


def test_counts_and_container_timestamps(clip):
    with open_footage(clip) as footage:
        assert footage.frame_count == footage.source_frame_count == 120
        assert footage.kind == "video" and footage.size_wh == (W, H)
        assert footage.fps == 25.0 and footage.fps_source == "container"
        np.testing.assert_array_equal(footage.frame_indices, np.arange(120))
        np.testing.assert_allclose(footage.timestamps_s, np.arange(120) / 25.0, atol=1e-9)
        assert [frame_value(img) for _, img in footage] == list(range(120))


def test_range_and_stride_keep_source_numbers(clip):
    footage = open_footage(clip, start=5, stop=20, step=4)
    np.testing.assert_array_equal(footage.frame_indices, [5, 9, 13, 17])
    np.testing.assert_allclose(footage.timestamps_s, np.array([5, 9, 13, 17]) / 25.0, atol=1e-9)
    assert [(n, frame_value(img)) for n, img in footage] == [(5, 5), (9, 9), (13, 13), (17, 17)]


def test_stop_past_the_end_stops_at_the_end(clip):
    assert open_footage(clip, start=110, stop=500).frame_indices.tolist() == list(range(110, 120))


def test_start_past_the_end_is_an_error(clip):
    with pytest.raises(InputError, match=r"clip.avi: start frame 120 is past the last frame \(119\)"):
        open_footage(clip, start=120)


@pytest.mark.parametrize("kwargs", [dict(step=0), dict(start=-1), dict(start=5, stop=5), dict(fps=0.0),
                                    dict(fps=float("nan"))])
def test_bad_arguments(clip, kwargs):
    with pytest.raises(ValueError):
        open_footage(clip, **kwargs)


def test_fps_override_rewrites_the_time_axis(clip):
    footage = open_footage(clip, start=10, step=10, fps=60.0)
    assert footage.fps == 60.0 and footage.fps_source == "argument"
    np.testing.assert_allclose(footage.timestamps_s, footage.frame_indices / 60.0)


def test_random_access_forwards_backwards_and_far(clip):
    footage = open_footage(clip)
    order = [0, 1, 2, 119, 3, 60, 61, 100, 5, 5, 118, 30]      # next frame, grab ahead, seek, cache
    assert [frame_value(footage.read(k)) for k in order] == order
    with pytest.raises(IndexError):
        footage.read(120)


def test_frames_are_read_only(clip):
    image = open_footage(clip).read(3)
    with pytest.raises(ValueError):
        image[0, 0, 0] = 1


def test_an_inexact_seek_falls_back_to_reading_forward(clip, monkeypatch):
    monkeypatch.setattr(video_module.VideoFile, "_seek_read", lambda self, index: None)
    footage = open_footage(clip)
    assert [frame_value(footage.read(k)) for k in (100, 70, 110)] == [100, 70, 110]


@pytest.mark.parametrize("fourcc, suffix", [("mp4v", ".mp4"), ("VP90", ".webm"), ("FFV1", ".mkv")])
def test_other_codecs(tmp_path, fourcc, suffix):
    path = write_video(tmp_path / f"clip{suffix}", 30, fps=30.0, fourcc=fourcc)
    footage = open_footage(path, step=7)
    assert footage.source_frame_count == 30 and footage.frame_indices.tolist() == [0, 7, 14, 21, 28]
    # container times are multiples of its time base (WebM: 1 ms)
    np.testing.assert_allclose(footage.timestamps_s, footage.frame_indices / 30.0, atol=1e-3)
    assert [frame_value(img) for _, img in footage] == [0, 7, 14, 21, 28]


@pytest.mark.parametrize("fast", [True, False])
def test_packet_listing_and_decoding_agree(clip, monkeypatch, fast):
    """Frames are counted from the packets (checked by decoding the last frame), or, without OpenCV's raw mode,
    by decoding every frame: the same counts and timestamps either way."""
    if not fast:
        monkeypatch.setattr(video_module.VideoFile, "_packet_times", lambda self: None)
    source = video_module.VideoFile(clip)
    assert source.scan == ("packets" if fast else "decoded")
    assert source.frame_count == 120 and source.size_wh == (W, H)
    np.testing.assert_allclose(source.timestamps_ms, np.arange(120) * 40.0, atol=1e-9)


def test_a_last_frame_that_does_not_decode_means_decoding_all(clip, monkeypatch):
    monkeypatch.setattr(video_module.VideoFile, "_last_frame_decodes", lambda self, stamps: False)
    assert video_module.VideoFile(clip).scan == "decoded"


def square_image(k: int) -> np.ndarray:
    """A still background with a white square whose place encodes ``k`` (< 70): an encoder predicts such frames
    from each other (a changing colour makes every frame a keyframe)."""
    image = np.tile(np.linspace(40, 120, W, dtype=np.uint8), (H, 1))[..., None].repeat(3, axis=2)
    x, y = 2 + (k % 10) * 6, 2 + (k // 10) * 6
    image[y:y + 5, x:x + 5] = 255
    return image


def square_value(image: np.ndarray) -> int:
    ys, xs = np.nonzero(image[..., 1] > 200)
    return int(round((xs.mean() - 4) / 6)) + 10 * int(round((ys.mean() - 4) / 6))


@pytest.fixture(scope="module")
def mpeg4(tmp_path_factory):
    """60 frames of MPEG-4 Part 2 with a keyframe every 12 (OpenCV's writer)."""
    path = tmp_path_factory.mktemp("mpeg4") / "clip.mp4"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 25.0, (W, H))
    for k in range(60):
        writer.write(square_image(k))
    writer.release()
    return path


def test_keyframes_from_the_packet_scan(clip, mpeg4):
    assert video_module.VideoFile(clip).keyframes.tolist() == list(range(120))          # MJPG: every frame
    assert video_module.VideoFile(mpeg4).keyframes.tolist() == [0, 12, 24, 36, 48]


def test_the_way_to_a_frame_decodes_the_fewest_frames(clip):
    video = video_module.VideoFile(clip)
    video.keyframes = np.array([0, 30, 60, 90])
    assert video._way_to(5) == "restart"                  # nothing open: reopen and read 5 frames
    video.read(10)                                        # the decoder now decodes frame 11 next
    assert video_module.SEEK_MARGIN == 16                 # OpenCV seeks to the keyframe before target - 16
    assert video._way_to(45) == "forward"                 # 34 grabs; a seek would decode 45 from keyframe 0
    assert video._way_to(50) == "seek"                    # 39 grabs; a seek decodes 20 from keyframe 30
    assert video._way_to(100) == "seek"                   # 89 grabs; a seek decodes 40 from keyframe 60
    assert video._way_to(5) == "seek"                     # behind: a seek decodes 5 from keyframe 0, no reopen
    video.keyframes = None                                # unknown keyframes: the fixed rule
    assert video._way_to(11 + video_module.GRAB_AHEAD) == "forward" and video._way_to(100) == "seek"


def test_random_access_between_keyframes(mpeg4):
    footage = open_footage(mpeg4)
    order = [0, 50, 13, 14, 40, 2, 59, 24, 23, 47, 36, 35]      # seeks, grabs ahead, reopens; across keyframes
    assert [square_value(footage.read(k)) for k in order] == order


def test_a_twin_reads_without_moving_the_decoder(clip):
    footage = open_footage(clip)
    footage.read(50)
    twin = footage.twin()
    assert twin.timestamps_s is footage.timestamps_s and twin.frame_count == footage.frame_count
    assert [frame_value(twin.read(k)) for k in (0, 1, 2)] == [0, 1, 2]
    assert footage._source._way_to(51) == "forward"        # still where it was


def test_truncated_file_is_an_error_naming_it(tmp_path):
    whole = write_video(tmp_path / "whole.avi", 30).read_bytes()
    cut = tmp_path / "cut.avi"
    cut.write_bytes(whole[: len(whole) // 2])
    with pytest.raises(InputError, match=r"cut.avi: truncated or damaged: the container says 30 frames"):
        open_footage(cut)


def test_a_frame_or_two_fewer_than_claimed_is_a_warning(tmp_path, monkeypatch, caplog):
    path = write_video(tmp_path / "short.avi", 30)
    original = video_module.VideoFile._read_header

    def claims_more(self, capture):
        original(self, capture)
        self.header_frame_count += 2

    monkeypatch.setattr(video_module.VideoFile, "_read_header", claims_more)
    with caplog.at_level(logging.WARNING):
        footage = open_footage(path)
    assert footage.frame_count == 30
    assert "the container says 32 frames, 30 decode" in caplog.text


@pytest.mark.parametrize("content, message", [(b"", "video file is empty"),
                                              (bytes(range(256)) * 40, "not a readable video"),
                                              (b"frame,x\n1,2\n", "not a readable video")])
def test_empty_and_garbage_files(tmp_path, content, message):
    path = tmp_path / "bad.mp4"
    path.write_bytes(content)
    with pytest.raises(InputError, match=f"bad.mp4: {message}"):
        open_footage(path)


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="nothing.mp4"):
        open_footage(tmp_path / "nothing.mp4")

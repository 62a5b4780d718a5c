"""Camera sync: synthetic offsets recovered to sub-frame precision, frame rates, ambiguity, offsets files."""

from __future__ import annotations

import json

import numpy as np
import pytest
from sync_scene import filmed

from base.errors import InputError
from capture.keypoints.tracks2d import Tracks2D
from triangulate.config import SyncConfig
from triangulate.offsets import CameraOffset, SyncResult, apply_offsets, load_offsets, save_offsets
from triangulate.sync import sync_tracks


def test_random_fractional_offsets_are_recovered():
    """The issue's floor: within 0.1 frame median and 0.25 frame worst, 1 px noise."""
    errors = []
    for seed in range(3):
        truth = np.r_[0.0, np.random.default_rng(seed).uniform(-20, 20, 3)]
        rig, tracks, _ = filmed(truth, seed=seed)
        result = sync_tracks(rig, tracks)
        assert result.reference == "cam_0" and not result.ambiguous
        errors += [cam.offset_frames - t for cam, t in zip(result.cameras[1:], truth[1:])]
        assert all(cam.confidence > 0.99 for cam in result.cameras)
    errors = np.abs(errors)
    assert np.median(errors) < 0.1                                     # measured: 0.020 frames
    assert errors.max() < 0.25                                         # measured: 0.032 frames


def test_different_frame_rates_are_aligned_by_time():
    truth = np.array([0.0, 7.3, -12.6, 4.45])                           # reference frames (60 fps)
    fps = [60.0, 59.94, 30.0, 60.0]
    rig, tracks, rates = filmed(truth, fps=fps, seed=4)
    result = sync_tracks(rig, tracks, fps=rates)
    got = np.array([cam.offset_s for cam in result.cameras]) * 60
    assert np.abs(got - truth).max() < 0.15                            # measured: 0.079 (the 30 fps camera)
    cam2 = result["cam_2"]
    assert cam2.fps == 30.0 and cam2.offset_frames == pytest.approx(cam2.offset_s * 30)
    # timestamps instead of frame rates: the same answer
    times = {n: np.arange(tracks.n_frames) / f for n, f in rates.items()}
    again = sync_tracks(rig, tracks, fps=rates, times=times)
    assert [c.offset_s for c in again.cameras] == [c.offset_s for c in result.cameras]


@pytest.fixture(scope="module")
def cam_2_first():
    """Offsets against camera 2 (a sync takes ~1.5 s of CPU, so two tests share this one)."""
    rig, tracks, _ = filmed([0.0, 2.0, -3.0, 5.0], seed=2)
    return rig, tracks, sync_tracks(rig, tracks, SyncConfig(reference="cam_2"))


def test_a_still_subject_is_ambiguous(caplog):
    rig, tracks, _ = filmed([0.0, 3.2, -4.0, 1.5], still=True, seed=1, duration_s=0.8)
    result = sync_tracks(rig, tracks)
    assert set(result.ambiguous) == {"cam_1", "cam_2", "cam_3"}
    for cam in result.cameras[1:]:
        assert "too little motion" in cam.warning and cam.motion_px < 0.2     # measured: 0.15-0.16 px per frame
    assert caplog.text.count("is ambiguous") == 3


def test_reference_and_bad_input(cam_2_first):
    rig, tracks, result = cam_2_first
    assert result.reference == "cam_2" and result["cam_2"].offset_s == 0.0
    assert result["cam_0"].offset_frames == pytest.approx(3.0, abs=0.1)
    with pytest.raises(InputError, match="reference camera 'cam_9'"):
        sync_tracks(rig, tracks, SyncConfig(reference="cam_9"))
    with pytest.raises(InputError, match="2\\+ cameras"):
        sync_tracks(rig.subset([0]), tracks)
    empty = Tracks2D(np.full_like(tracks.xy, np.nan), np.zeros_like(tracks.score), tracks.joint_names,
                     tracks.camera_names, 60.0)
    with pytest.raises(InputError, match="10\\+ frames"):
        sync_tracks(rig, empty)


def test_apply_offsets_shifts_whole_frames_exactly_and_interpolates_between():
    rig, tracks, _ = filmed([0.0, 0.0, 0.0, 0.0], noise_px=0.0, seed=3)
    late = tracks.xy.copy()
    late[1, :-7], late[1, -7:] = tracks.xy[1, 7:], np.nan             # camera 1 started 7 frames late
    shifted = Tracks2D(late, np.where(np.isfinite(late).all(-1), tracks.score, 0.0), tracks.joint_names,
                       tracks.camera_names, 60.0)
    offsets = SyncResult("cam_0", tuple(CameraOffset(n, 60.0, (7 if n == "cam_1" else 0) / 60) for n in rig.names))
    back = apply_offsets(shifted, offsets)
    np.testing.assert_array_equal(back.xy[1, 7:], tracks.xy[1, 7:])   # bit for bit
    assert np.isnan(back.xy[1, :7]).all()
    np.testing.assert_array_equal(back.xy[[0, 2, 3]], tracks.xy[[0, 2, 3]])
    half = SyncResult("cam_0", tuple(CameraOffset(n, 60.0, 0.5 / 60) for n in rig.names))
    mid = apply_offsets(tracks, half)                                  # the reference moves too: the clock
    np.testing.assert_array_equal(mid.xy[0], tracks.xy[0])
    with pytest.raises(InputError, match="no offset for cameras"):
        apply_offsets(tracks, SyncResult("cam_0", offsets.cameras[:2]), source="o.json")


def test_applying_ambiguous_offsets_warns(caplog):
    rig, tracks, _ = filmed([0.0, 0.0, 0.0, 0.0], noise_px=0.0, seed=3, duration_s=0.3)
    flagged = SyncResult("cam_0", tuple(CameraOffset(n, 60.0, 0.0, ambiguous=n == "cam_2") for n in rig.names))
    apply_offsets(tracks, flagged, source="o.json")
    assert "o.json: applying offsets that mitori sync flagged as ambiguous, for cameras ['cam_2']" in caplog.text


def test_offsets_file_round_trip(tmp_path, cam_2_first):
    rig, _, result = cam_2_first
    save_offsets(result, tmp_path / "offsets.json")
    doc = json.loads((tmp_path / "offsets.json").read_text())
    assert doc["reference"] == "cam_2" and doc["cameras"][3]["offset_frames"] == pytest.approx(8.0, abs=0.1)
    back = load_offsets(tmp_path / "offsets.json")
    assert back.names == rig.names
    np.testing.assert_allclose([c.offset_s for c in back.cameras], [c.offset_s for c in result.cameras],
                               atol=1e-6)                               # rounded to 1e-6 s in the file


@pytest.mark.parametrize("text, message", [
    ("", "not a valid JSON file"),
    ('{"cameras": [{"name": "a", "offset_s": 0.1}', "not a valid JSON file"),
    ("[]", "non-empty 'cameras' list"),
    ('{"cameras": []}', "non-empty 'cameras' list"),
    ('{"cameras": [{"offset_s": 0.1}]}', "expected an object with a 'name'"),
    ('{"cameras": [{"name": "a"}]}', "needs 'offset_s'"),
    ('{"cameras": [{"name": "a", "offset_s": "0.1"}]}', "offset_s: expected a finite number"),
    ('{"cameras": [{"name": "a", "offset_s": NaN}]}', "offset_s: expected a finite number"),
    ('{"cameras": [{"name": "a", "offset_frames": 2, "fps": 0}]}', "fps: expected a positive number"),
    ('{"cameras": [{"name": "a", "offset_s": 0}, {"name": "a", "offset_s": 1}]}', "names repeat"),
    ('{"reference": "b", "cameras": [{"name": "a", "offset_s": 0}]}', "reference 'b' is not among"),
])
def test_bad_offsets_file_is_one_clear_error(tmp_path, text, message):
    path = tmp_path / "offsets.json"
    path.write_text(text)
    with pytest.raises(InputError, match=message) as info:
        load_offsets(path)
    assert str(path) in str(info.value)


def test_hand_written_offsets_in_frames(tmp_path):
    path = tmp_path / "o.json"
    path.write_text('{"cameras": [{"name": "a", "offset_s": 0}, {"name": "b", "offset_frames": 6, "fps": 30}]}')
    offsets = load_offsets(path)
    assert offsets.reference == "a" and offsets["b"].offset_s == pytest.approx(0.2)

"""The leave-one-camera-out error: known answers on synthetic rigs, the score gate, frame ranges, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from base.errors import InputError
from base.joints import LIMB_JOINTS
from capture.keypoints.tracks2d import Tracks2D
from mitori.synthetic import batting_swing, body_proportions, observe, ring_rig
from triangulate.config import TriangulateConfig
from triangulate.dlt import dlt_points
from triangulate.holdout import bone_length_sd, configured, leave_one_camera_out, plain_dlt
from triangulate.observations import prepare
from triangulate.points import triangulate


@pytest.fixture(scope="module")
def scene():
    rig = ring_rig(4, seed=2)
    motion = batting_swing(body_proportions(1.75), seed=0, duration_s=1.0)     # 60 frames
    return rig, motion, observe(rig, motion, noise_px=0.0)


def _with(tracks: Tracks2D, xy=None, score=None) -> Tracks2D:
    return Tracks2D(tracks.xy if xy is None else xy, tracks.score if score is None else score,
                    tracks.joint_names, tracks.camera_names, tracks.fps)


@pytest.mark.parametrize("method", [plain_dlt(), configured(TriangulateConfig(smooth=False))])
def test_noise_free_is_zero(scene, method):
    rig, _, tracks = scene
    result = leave_one_camera_out(rig, tracks, method)
    assert result.camera_names == rig.names
    assert np.all(result.median_px < 1e-6)                             # measured: 1e-13 px
    assert np.all(result.compared == 60 * 12)                          # every limb joint seen, score 0.85+


def test_noise_free_with_smoothing_is_close(scene):
    """Refining the clip (smoothness + bone lengths) costs exactness on a fast swing; the default (auto) does
    not smooth noise-free input."""
    rig, _, tracks = scene
    smoothed = configured(TriangulateConfig(smooth=True))
    assert np.all(leave_one_camera_out(rig, tracks, smoothed).median_px < 0.6)     # measured 0.28-0.40 px
    assert np.all(leave_one_camera_out(rig, tracks, configured()).median_px < 1e-6)


def test_a_shifted_camera_shows_its_shift(scene):
    """Camera 2's detections 10 px off: left out, the other three triangulate exactly, so its median is 10 px."""
    rig, _, tracks = scene
    xy = tracks.xy.copy()
    xy[2] += np.array([6.0, 8.0])
    result = leave_one_camera_out(rig, _with(tracks, xy))
    assert result.median_px[2] == pytest.approx(10.0, abs=1e-6)
    assert np.all(result.median_px[[0, 1, 3]] > 0.5)                   # camera 2 spoils the others' points
    assert result.mean_px == pytest.approx(result.median_px.mean())


def test_scores_below_the_gate_are_neither_used_nor_compared(scene, rng):
    rig, _, tracks = scene
    xy, score = tracks.xy.copy(), tracks.score.copy()
    xy[2] += np.array([6.0, 8.0])
    junk = rng.random(score.shape) < 0.3                                # 30 % gross outliers, all with score 0.1
    xy[junk] += rng.uniform(50, 200, xy[junk].shape)
    score[junk] = 0.1
    result = leave_one_camera_out(rig, _with(tracks, xy, score))
    assert result.median_px[2] == pytest.approx(10.0, abs=1e-6)
    good = ~junk[:, :, [tracks.joint_names.index(j) for j in LIMB_JOINTS]]
    # compared: the left-out camera's good detections of points that 2+ good other cameras triangulate
    expected = [(good[c] & (np.delete(good, c, axis=0).sum(0) >= 2)).sum() for c in range(4)]
    np.testing.assert_array_equal(result.compared, expected)


def test_frame_range(scene):
    rig, _, tracks = scene
    xy = tracks.xy.copy()
    xy[1, :30] += 100.0                                                 # only the first half is bad
    late = leave_one_camera_out(rig, _with(tracks, xy), frames=(30, 60))
    assert late.frames == (30, 60) and np.all(late.compared == 30 * 12)
    assert np.all(late.median_px < 1e-6)
    assert leave_one_camera_out(rig, _with(tracks, xy), frames=(0, 30)).median_px[1] == pytest.approx(
        100 * np.sqrt(2), abs=1e-6)


def test_the_method_sees_only_the_other_cameras(scene):
    rig, _, tracks = scene
    seen = []

    def spy(cameras, sub):
        seen.append((cameras.names, sub.camera_names, sub.joint_names, sub.n_frames))
        return plain_dlt()(cameras, sub)

    leave_one_camera_out(rig, tracks, spy, frames=(10, 20))
    assert [s[0] for s in seen] == [tuple(n for n in rig.names if n != left) for left in rig.names]
    assert all(s[0] == s[1] and s[2] == LIMB_JOINTS and s[3] == 10 for s in seen)


def test_noise_and_the_default_config(scene):
    """1 px noise: the median of a 2D distance of two noisy points is about 1.2-1.6 px; both methods agree."""
    rig, motion, _ = scene
    noisy = observe(rig, motion, noise_px=1.0, seed=3)
    base = leave_one_camera_out(rig, noisy)
    default = leave_one_camera_out(rig, noisy, configured(TriangulateConfig()))
    assert 1.0 < base.mean_px < 2.0                                    # measured: 1.50 px
    assert abs(default.mean_px - base.mean_px) < 0.2                   # measured: 0.01 px


def test_the_baseline_is_the_plain_dlt(scene):
    """No robust gate and no Gauss-Newton step, whatever ``triangulate()``'s own defaults are (robust + 1 step)."""
    rig, motion, _ = scene
    noisy = observe(rig, motion, noise_px=1.0, seed=3)
    xyz = plain_dlt()(rig, noisy)
    linear = dlt_points(rig, prepare(rig, noisy.xy, (noisy.score >= 0.3).astype(float)), 2)
    # triangulate() runs the planar layout (triangulate.planar): the same solve, other summation order
    np.testing.assert_allclose(xyz, linear.reshape(xyz.shape), rtol=0, atol=1e-12)   # measured 4e-16 m
    assert np.nanmax(np.abs(xyz - triangulate(rig, noisy.xy, noisy.score))) > 1e-4   # the defaults: 2.6 mm


def test_bad_input(scene):
    rig, _, tracks = scene
    two = Tracks2D(tracks.xy[:2], tracks.score[:2], tracks.joint_names, tracks.camera_names[:2], tracks.fps)
    with pytest.raises(InputError, match="at least 3 cameras"):
        leave_one_camera_out(rig, two)
    with pytest.raises(ValueError, match="frames"):
        leave_one_camera_out(rig, tracks, frames=(50, 70))
    with pytest.raises(InputError, match="no joints"):
        leave_one_camera_out(rig, tracks, joints=("left_toe",))
    with pytest.raises(InputError, match="calibration lacks"):
        leave_one_camera_out(rig.subset([0, 1, 2]), tracks)


def test_bone_length_sd(scene, rng):
    _, motion, _ = scene
    rigid = bone_length_sd(motion.xyz, motion.joint_names)
    assert len(rigid) == 8 and max(rigid.values()) < 1e-9             # forward kinematics: exact lengths
    noisy = motion.xyz + rng.normal(0, 0.01, motion.xyz.shape)         # 1 cm per coordinate
    sd = np.mean(list(bone_length_sd(noisy, motion.joint_names).values()))
    assert 0.011 < sd < 0.017                                          # sqrt(2) * 1 cm along the bone: 1.41 cm

"""Temporal refinement, gap filling and filters on smooth synthetic motion."""

from __future__ import annotations

import numpy as np
import pytest

from base.joints import COCO17, COCO_BONES
from mitori.synthetic import batting_swing, body_proportions, observe, ring_rig
from triangulate import butterworth, fill_gaps, refine_clip, savitzky_golay, triangulate_robust, triangulate_tracks
from triangulate.config import TriangulateConfig
from triangulate.observations import prepare, whitening
from triangulate.refine import difference_bands


@pytest.fixture(scope="module")
def swing():
    rig = ring_rig(4, seed=0, k1=-0.2)
    motion = batting_swing(body_proportions(1.75), seed=0)
    return rig, motion, observe(rig, motion, noise_px=1.0, seed=1)


def _err(xyz, truth):
    return float(np.nanmean(np.linalg.norm(xyz - truth, axis=-1)))


def _refine(rig, tracks, bones=(), **settings):
    """Robust DLT, then the clip-wide refinement with ``[triangulate]`` ``settings``."""
    tri = triangulate_robust(rig, tracks.xy, tracks.score)
    obs = prepare(rig, tracks.xy, tracks.score)
    used = np.moveaxis(tri.used, 0, -1).reshape(-1, len(rig))
    conf = TriangulateConfig(**settings)
    return tri, refine_clip(rig, tri.xyz, obs, whitening(rig, obs.u), used, conf, bones)[0]


@pytest.mark.parametrize("derivative", ["acceleration", "jerk"])
def test_refinement_cuts_the_error_by_40_percent(swing, derivative):
    rig, motion, tracks = swing
    tri, X = _refine(rig, tracks, smooth_derivative=derivative, smooth_sigma_mm=1.5)
    # measured: 3.34 mm -> 1.72 mm (acceleration, -49 %), 1.68 mm (jerk, -50 %)
    assert _err(X, motion.xyz) <= 0.6 * _err(tri.xyz, motion.xyz)


def test_bone_term_is_consistent(swing):
    rig, motion, tracks = swing
    bones = tuple((COCO17.index(a), COCO17.index(b)) for a, b in COCO_BONES)
    tri, X = _refine(rig, tracks, smooth_sigma_mm=1.5, bones=bones, bone_sigma_mm=5.0)
    _, plain = _refine(rig, tracks, smooth_sigma_mm=1.5)
    spread = [np.std(np.linalg.norm(X[:, a] - X[:, b], axis=-1)) for a, b in bones]
    spread_plain = [np.std(np.linalg.norm(plain[:, a] - plain[:, b], axis=-1)) for a, b in bones]
    # bone lengths vary less over the clip than without the term (measured 1.4 mm vs 1.6 mm)
    assert np.mean(spread) < np.mean(spread_plain)
    assert _err(X, motion.xyz) <= 0.6 * _err(tri.xyz, motion.xyz)  # measured -49 %


def test_noise_free_refinement_stays_close(swing):
    rig, motion, _ = swing
    tracks = observe(rig, motion, noise_px=0.0, seed=2)
    _, X = _refine(rig, tracks, smooth_sigma_mm=1.5)
    # the smoothness prior biases fast phases slightly: measured mean 0.4 mm
    assert _err(X, motion.xyz) < 0.001


def test_gaps_are_bridged_by_smoothness_and_long_gaps_stay_nan(swing):
    rig, motion, tracks = swing
    xy = tracks.xy.copy()
    xy[:, 40:45, 9] = np.nan           # a 5-frame gap of the left wrist in every camera
    xy[:, 60:100, 10] = np.nan         # a 40-frame gap of the right wrist
    from capture.keypoints.tracks2d import Tracks2D

    gappy = Tracks2D(xy, np.where(np.isnan(xy).any(-1), 0, tracks.score), tracks.joint_names,
                     tracks.camera_names, tracks.fps)
    conf = TriangulateConfig(smooth=True, max_gap_frames=10)
    out, quality = triangulate_tracks(rig, gappy, conf=conf)
    assert np.isfinite(out.xyz[40:45, 9]).all() and np.isnan(out.xyz[60:100, 10]).all()
    # a filled 5-frame gap lands within a few cm (measured 6 mm)
    assert _err(out.xyz[40:45, 9], motion.xyz[40:45, 9]) < 0.03
    assert quality["summary"]["reconstructed_fraction"] < 1.0


def test_difference_bands_match_dense():
    for order in (1, 2, 3):
        D = np.diff(np.eye(12), n=order, axis=0)
        dense = D.T @ D
        bands = difference_bands(12, order)
        for m in range(order + 1):
            np.testing.assert_allclose(bands[m, :12 - m], np.diag(dense, m), atol=1e-12)


def test_fill_gaps_linear_and_limited():
    x = np.arange(10.0)[:, None, None] * np.ones((1, 2, 3))
    x[2:4, 0] = np.nan
    x[5:9, 1] = np.nan
    np.testing.assert_allclose(fill_gaps(x), np.arange(10.0)[:, None, None] * np.ones((1, 2, 3)))
    limited = fill_gaps(x, max_gap_frames=2)
    assert np.isfinite(limited[:, 0]).all() and np.isnan(limited[5:9, 1]).all()
    assert np.isnan(fill_gaps(np.full((4, 1, 3), np.nan))).all()


def test_filters_remove_noise_and_keep_nan(rng):
    t = np.arange(300) / 100.0
    truth = np.stack([np.sin(2 * np.pi * t), np.cos(2 * np.pi * t), t], -1)[:, None]
    noisy = truth + rng.normal(0, 0.01, truth.shape)
    noisy[50] = np.nan
    for smooth in (butterworth(noisy, 100.0, 6.0), savitzky_golay(noisy, 21)):
        assert np.isnan(smooth[50]).all()
        # measured: 10 mm noise -> ~3 mm
        assert np.nanmean(np.abs(smooth - truth)) < 0.5 * np.nanmean(np.abs(noisy - truth))
    with pytest.raises(ValueError, match="cutoff"):
        butterworth(noisy, 100.0, 60.0)

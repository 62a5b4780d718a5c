"""The default robust gate follows each camera's measured noise: a noisy camera keeps its good observations,
a precise one still loses its gross outliers; chunked and sampled batches give the same points."""

from __future__ import annotations

import numpy as np
import pytest

from mitori.synthetic import ring_rig
from triangulate import points, triangulate, triangulate_robust
from triangulate.config import TriangulateConfig
from triangulate.planar_quality import measure_gate


@pytest.fixture(scope="module")
def scene():
    rng = np.random.default_rng(1301)
    rig = ring_rig(4, seed=13, k1=-0.1)
    pts = rng.uniform([-0.6, -0.6, 0.3], [0.6, 0.6, 1.8], (400, 6, 3))       # 400 frames x 6 joints
    xy = rig.project(pts)
    sigma = np.array([8.0, 1.0, 1.0, 1.0])                                      # camera 0: a poor calibration
    xy = xy + rng.normal(size=xy.shape) * sigma[:, None, None, None]
    gross = rng.random(xy.shape[:-1]) < 0.05
    gross[0] = False
    angle = rng.uniform(0, 2 * np.pi, gross.sum())
    xy[gross] += rng.uniform(60, 200, gross.sum())[:, None] * np.stack([np.cos(angle), np.sin(angle)], -1)
    return rig, pts, xy, gross


def test_noisy_camera_keeps_its_good_observations(scene):
    rig, pts, xy, gross = scene
    noise = triangulate_robust(rig, xy)
    fixed = triangulate_robust(rig, xy, conf=TriangulateConfig(gate="fixed"))
    kept_noise, kept_fixed = noise.used[0].mean(), fixed.used[0].mean()
    # measured: the noise gate keeps 98.8 % of camera 0's observations, the fixed 10 px gate 85.0 %
    assert kept_noise > 0.97
    assert kept_fixed < 0.9
    # gross outliers of the precise cameras are still dropped: measured 1.7 % of them kept
    assert (noise.used & gross).sum() <= 0.03 * gross.sum()
    # Keeping the noisy camera at its confidence weight costs some 3D accuracy on this synthetic scene
    # (measured 14.2 mm vs 11.7 mm, 1.22x); weighting cameras by inverse noise measured worse on real footage.
    e_noise = np.nanmean(np.linalg.norm(noise.xyz - pts, axis=-1))
    e_fixed = np.nanmean(np.linalg.norm(fixed.xyz - pts, axis=-1))
    assert e_noise <= 1.3 * e_fixed


def test_gate_is_per_camera_and_joint(scene):
    rig, _, xy, _ = scene
    gate = measure_gate(rig, xy, None, TriangulateConfig())
    assert gate.shape == (4, 6)
    # camera 0's 8 px noise gives a gate well above the others' (measured 22-23 px vs 6-13 px: the all-camera
    # fit spreads camera 0's errors onto the rest)
    assert gate[0].min() > 1.5 * gate[1:].max()
    assert (gate >= TriangulateConfig().min_gate_px).all()


def test_chunks_and_sample_give_the_same_points(scene, monkeypatch):
    rig, _, xy, _ = scene
    whole = triangulate(rig, xy)
    monkeypatch.setattr(points, "_CHUNK", 60)          # 10 frames per chunk
    np.testing.assert_allclose(triangulate(rig, xy), whole, atol=1e-12, equal_nan=True)
    monkeypatch.setattr(points, "_SAMPLE", 1200)       # gate measured on every 2nd frame: nearly the same
    sampled = triangulate(rig, xy)
    agree = np.isclose(sampled, whole, atol=1e-9).all(-1) | (np.isnan(sampled).all(-1) & np.isnan(whole).all(-1))
    assert agree.mean() > 0.99                         # measured 99.9 %: a point or two near the gate flips

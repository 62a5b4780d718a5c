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


def _medians_by_definition(err, n_groups, least=10):
    """``(C, G)`` per camera and group ``i % G`` of ``err (N, C)``: the median of its finite errors, else the
    camera's, else everything pooled (fewer than ``least`` errors fall back)."""
    finite = np.isfinite(err)
    pooled = np.median(err[finite]) if finite.sum() >= least else np.nan
    out = np.full((err.shape[1], n_groups), np.nan)
    for k in range(err.shape[1]):
        ok = finite[:, k]
        own = np.median(err[ok, k]) if ok.sum() >= least else pooled
        for g in range(n_groups):
            sel = ok & (np.arange(len(err)) % n_groups == g)
            out[k, g] = np.median(err[sel, k]) if sel.sum() >= least else own
    return out


def test_gate_medians_as_defined_bit_for_bit():
    """The one-partition medians on contiguous camera rows give np.median's numbers exactly, with missing
    errors, groups too small for a median of their own and cameras that see almost nothing."""
    from triangulate.robust import _median, _medians

    rng = np.random.default_rng(7)
    for size in (1, 2, 9, 10, 11, 4096, 4097):
        a = rng.rayleigh(2.0, size)
        assert _median(a) == np.median(a)
    for trial in range(200):
        n_groups, rows, cams = int(rng.choice([1, 3, 17])), int(rng.integers(0, 30)), int(rng.integers(1, 5))
        err = rng.rayleigh(2.0, (rows * n_groups, cams))
        err[rng.random(err.shape) < rng.choice([0.0, 0.3, 0.97])] = np.nan
        np.testing.assert_array_equal(_medians(np.ascontiguousarray(err.T), n_groups),
                                      _medians_by_definition(err, n_groups))

"""Undistortion in blocks (the linear-time path): the same numbers as one long Newton iteration, to 1e-12."""

from __future__ import annotations

import numpy as np
import pytest

from capture.cameras import distortion
from capture.cameras.distortion import distort_pinhole, undistort_pinhole
from capture.cameras.projection import affine2
from mitori.synthetic import ring_rig


def _reference(xy_d, dist):
    """Newton to a fixed 20 steps on all points at once: what the blocks must agree with."""
    k1, k2, p1, p2, k3 = dist
    xd, yd = xy_d[..., 0], xy_d[..., 1]
    r2 = xd * xd + yd * yd
    start = 1 + r2 * (-k1 + r2 * (3 * k1 * k1 - k2))
    x, y = xd * start, yd * start
    for _ in range(20):
        dx, dy = distortion._pinhole_newton_step(x, y, xd, yd, k1, k2, p1, p2, k3)
        x, y = x + dx, y + dy
    return np.stack([x, y], -1)


@pytest.mark.parametrize("dist", [(-0.2, 0.05, 0.001, -0.002, 0.0), (0.1, -0.05, 0.0, 0.0, 0.01)])
def test_blocks_agree_with_one_long_iteration(dist, rng):
    dist = np.array(dist)
    n = 3 * distortion._BLOCK + 17                              # several blocks and a ragged end
    truth = rng.uniform(-0.6, 0.6, (n, 2))
    xy_d = distort_pinhole(truth, dist)
    xy_d[5] = np.nan
    got = undistort_pinhole(xy_d, dist)
    ref = _reference(xy_d, dist)
    assert np.isnan(got[5]).all()
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)    # measured max 1.1e-16
    np.testing.assert_allclose(got[np.arange(n) != 5], truth[np.arange(n) != 5], atol=1e-12)


def test_stacked_lenses_and_batch_shapes(rng):
    dists = np.array([[-0.2, 0.05, 0, 0, 0], [0.05, 0.0, 0.001, 0.0, 0.0]])
    xy_d = rng.uniform(-0.5, 0.5, (2, 7, 3, 2))
    got = undistort_pinhole(xy_d, dists)
    for c in range(2):
        np.testing.assert_allclose(got[c], _reference(xy_d[c], dists[c]), atol=1e-12)


def test_affine2_matches_the_matrix_product(rng):
    rig = ring_rig(2, seed=1, k1=-0.1)
    xy = rng.uniform(0, 1900, (1000, 2))
    np.testing.assert_allclose(affine2(xy, rig.K[0]), xy @ rig.K[0, :2, :2].T + rig.K[0, :2, 2], rtol=1e-15,
                               atol=1e-12)
    pts = rng.uniform([-0.5, -0.5, 1.0], [0.5, 0.5, 2.0], (500, 3))
    np.testing.assert_allclose(rig.undistort(rig.project(pts)), rig.to_camera(pts)[..., :2]
                               / rig.to_camera(pts)[..., 2:], atol=1e-12)

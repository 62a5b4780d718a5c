"""The analytic Jacobian of the pinhole lens model against central finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from capture.cameras.distortion import distort_pinhole, pinhole_jacobian


@pytest.mark.parametrize("dist", [(-0.2, 0.05, 1e-3, -1e-3, -0.01), (0.1, -0.3, -4e-3, 2e-3, 0.2), (0, 0, 0, 0, 0)])
def test_pinhole_jacobian_matches_finite_differences(rng, dist):
    dist = np.array(dist)
    x, y = rng.uniform(-0.8, 0.8, (2, 500))                 # normalised coordinates across a wide image
    a, b, c, d = pinhole_jacobian(x, y, dist)
    h = 1e-6

    def at(dx, dy):
        return distort_pinhole(np.stack([x + dx, y + dy], -1), dist)

    ddx, ddy = (at(h, 0) - at(-h, 0)) / (2 * h), (at(0, h) - at(0, -h)) / (2 * h)
    analytic = np.stack([np.stack([a, b], -1), np.stack([c, d], -1)], -2)     # rows: xd, yd; columns: x, y
    numeric = np.stack([ddx, ddy], -1)
    # central differences: truncation ~h^2, round-off ~1e-16 / h = 1e-10 (measured max 1.6e-10)
    np.testing.assert_allclose(analytic, numeric, atol=1e-8, rtol=0)


def test_a_wrong_jacobian_would_be_caught(rng):
    """The check above can fail: a sign slip in a tangential term is off by far more than its tolerance."""
    x, y = rng.uniform(-0.8, 0.8, (2, 50))
    dist = np.array([-0.2, 0.05, 1e-3, -1e-3, -0.01])
    a, _, _, _ = pinhole_jacobian(x, y, dist)
    wrong = a - 4 * dist[2] * y                                 # 2 p1 y with the wrong sign
    h = 1e-6
    num = (distort_pinhole(np.stack([x + h, y], -1), dist) - distort_pinhole(np.stack([x - h, y], -1), dist))
    assert np.abs(wrong - num[:, 0] / (2 * h)).max() > 1e-4

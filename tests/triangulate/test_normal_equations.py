"""The Gauss-Newton system of the pixel reprojection error (``normal_equations``) against finite differences."""

from __future__ import annotations

import numpy as np
import pytest
from rigs import make_rig

from triangulate.observations import normal_equations, prepare, squared_errors, whitening


def _problem(rng, fisheye, offset_px):
    rig = make_rig(4, seed=5, fisheye=fisheye)
    X = rng.uniform(-0.5, 0.5, (40, 3)) + [0.0, 0.0, 1.0]
    xy = rig.project(X) + rng.normal(0, offset_px, (4, 40, 2))
    obs = prepare(rig, xy)
    M = whitening(rig, obs.u)
    weight2 = rng.uniform(0.2, 1.0, obs.w.shape)
    return rig, X, obs, M, weight2


def _cost(rig, X, obs, M, weight2):
    """``0.5 sum_c w_c^2 e_c^2`` per point: the objective whose gradient g and Gauss-Newton matrix H are."""
    return 0.5 * (weight2 * squared_errors(rig, X, obs.u, M)).sum(1)


@pytest.mark.parametrize("fisheye", [False, True])
def test_gradient_matches_finite_differences(rng, fisheye):
    rig, X, obs, M, weight2 = _problem(rng, fisheye, offset_px=3.0)       # residuals of a few pixels
    _, _, g = normal_equations(rig, X, obs.u, M, weight2)
    h, numeric = 1e-7, np.empty_like(X)
    for k in range(3):
        step = np.zeros(3)
        step[k] = h
        numeric[:, k] = (_cost(rig, X + step, obs, M, weight2) - _cost(rig, X - step, obs, M, weight2)) / (2 * h)
    # px^2 / m, |g| up to ~3e3; central differences: measured error 1e-9 of max |g| (pinhole and fisheye)
    np.testing.assert_allclose(g, numeric, rtol=0, atol=1e-6 * np.abs(g).max())


@pytest.mark.parametrize("fisheye", [False, True])
def test_gauss_newton_matrix_is_the_hessian_at_zero_residual(rng, fisheye):
    """Where every residual is zero, J^T W J is the exact Hessian: the finite differences of g must give H."""
    rig, X, obs, M, weight2 = _problem(rng, fisheye, offset_px=0.0)
    _, H6, _ = normal_equations(rig, X, obs.u, M, weight2)
    H = H6[:, [[0, 1, 2], [1, 3, 4], [2, 4, 5]]]
    h, numeric = 1e-6, np.empty_like(H)
    for k in range(3):
        step = np.zeros(3)
        step[k] = h
        g_plus = normal_equations(rig, X + step, obs.u, M, weight2)[2]
        g_minus = normal_equations(rig, X - step, obs.u, M, weight2)[2]
        numeric[:, :, k] = (g_plus - g_minus) / (2 * h)
    # px^2 / m^2, entries up to ~3e5; measured error 1.2e-10 of max |H| (pinhole and fisheye)
    np.testing.assert_allclose(H, numeric, rtol=0, atol=1e-7 * np.abs(H).max())

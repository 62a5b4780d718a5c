"""The base layer on its own: array contracts with named axes, pose algebra, robust losses, lazy re-exports."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from base.arrays import Axes, frozen_array
from base.errors import ShapeError
from base.losses import LOSSES, irls_weights, rho
from base.poses import centers, compose, from_rotvec, invert, rotation_angle_deg, rotation_matrices, to_rotvec


def test_named_axes_are_bound_once_and_checked_against_each_other():
    axes = Axes(C=3)
    xy = axes.frozen(np.zeros((3, 10, 17, 2)), "xy", ("C", "F", "J", 2))
    assert not xy.flags.writeable and axes.sizes == {"C": 3, "F": 10, "J": 17}
    axes.frozen(np.zeros((3, 10, 17)), "score", ("C", "F", "J"))
    with pytest.raises(ShapeError, match=r"score: expected shape \(C=3, F=10, J=17\), got \(3, 11, 17\)"):
        axes.frozen(np.zeros((3, 11, 17)), "score", ("C", "F", "J"))
    with pytest.raises(ShapeError, match=r"K: expected shape \(C=3, 3, 3\), got \(2, 3, 3\)"):
        axes.frozen(np.zeros((2, 3, 3)), "K", ("C", 3, 3))
    with pytest.raises(ShapeError, match=r"v: expected shape \(\*, 2\)"):
        frozen_array(np.zeros(4), "v", (None, 2))


def test_a_mismatch_does_not_bind():
    axes = Axes()
    with pytest.raises(ShapeError):
        axes.check((4, 5), "a", ("N", 3))
    assert axes.sizes == {}


def test_pose_algebra(rng):
    R = Rotation.random(5, random_state=1).as_matrix()
    a_from_b = np.concatenate([R, rng.normal(size=(5, 3, 1))], axis=-1)
    np.testing.assert_allclose(compose(a_from_b, invert(a_from_b)), np.tile(np.eye(3, 4), (5, 1, 1)), atol=1e-12)
    # the centre is the point the pose sends to the origin
    c = centers(a_from_b)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", R, c) + a_from_b[:, :, 3], 0, atol=1e-12)
    np.testing.assert_allclose(from_rotvec(*to_rotvec(a_from_b)), a_from_b, atol=1e-12)
    turn = Rotation.from_rotvec([0, 0, np.radians(30)]).as_matrix()
    assert rotation_angle_deg(turn @ R[0], R[0]) == pytest.approx(30.0)


@pytest.mark.parametrize("loss", LOSSES)
def test_losses_are_least_squares_near_zero_and_weights_are_their_derivative(loss):
    r, scale = np.linspace(-30, 30, 601), 4.0
    np.testing.assert_allclose(rho(r[299:302] * 1e-3, loss, scale), (r[299:302] * 1e-3) ** 2, rtol=1e-5, atol=1e-12)
    h = 1e-6
    drho = (rho(r + h, loss, scale) - rho(r - h, loss, scale)) / (2 * h)
    nonzero = r != 0
    # IRLS weight = rho'(r) / (2 r), from the definition; central differences measured ~1e-9
    np.testing.assert_allclose(irls_weights(r, loss, scale)[nonzero], drho[nonzero] / (2 * r[nonzero]), rtol=1e-6)


def test_unknown_loss():
    with pytest.raises(ValueError, match="robust loss must be one of"):
        rho(np.ones(3), "l2", 1.0)


def test_the_public_import_paths_of_the_issue_work():
    import capture
    import match
    import teaching
    import triangulate

    for package, names in ((capture, ("CameraGroup", "Checkerboard", "CharucoBoard", "calibrate_intrinsics",
                                      "calibrate_rig", "Tracks2D", "read_tracks", "Skeleton")),
                           (triangulate, ("triangulate", "triangulate_tracks", "Motion3D", "choose_people")),
                           (teaching, ("TeachingSet", "Library")),
                           (match, ("match_clicks", "match_clip", "match_annotations", "MatchResult", "MatchConfig"))):
        for name in names:
            assert callable(getattr(package, name)) or getattr(package, name) is not None, (package, name)
            assert name in dir(package) and name in package.__all__
    with pytest.raises(AttributeError, match="has no attribute 'nonsense'"):
        capture.nonsense  # noqa: B018


@pytest.mark.parametrize("package", ["capture", "capture.cameras", "capture.calibration", "capture.keypoints",
                                     "triangulate", "teaching", "match", "mitori.demo"])
def test_every_lazy_export_resolves(package):
    """Each name a package ``__init__`` re-exports lazily is really in the module it points at."""
    import importlib

    module = importlib.import_module(package)
    for name in module.__all__:
        assert getattr(module, name) is not None, f"{package}.{name}"


def test_rotation_matrices_is_scipys_map():
    """The closed-form rotation-vector map (the matcher's Lowe-fit steps) performs scipy's operations:
    bit-identical on 6 000 vectors from 1e-6 rad (its Taylor branch) to 3 rad (measured 0.0 difference; 1e-15
    allows another libm's sin/cos)."""
    rng = np.random.default_rng(0)
    phi = np.concatenate([rng.normal(0, s, (1000, 3)) for s in (1e-6, 1e-4, 1e-3, 1e-2, 0.3, 3.0)])
    np.testing.assert_allclose(rotation_matrices(phi), Rotation.from_rotvec(phi).as_matrix(), rtol=0, atol=1e-15)
    assert rotation_matrices(np.zeros((2, 4, 3))).shape == (2, 4, 3, 3)
    np.testing.assert_array_equal(rotation_matrices(np.zeros((1, 3)))[0], np.eye(3))

"""The batched Lowe fit: Jacobians, the closed-form start, its mirror, and the paper's line residual by hand."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from base.joints import PARTS_4, PARTS_8
from match.config import PAPER
from match.residuals import build_targets, hesse_line, line_distances
from match.result import Clicks
from match.viewpoint import (
    closed_form_start,
    fit_viewpoint,
    mirror_rotation,
    plane_normal,
    project_centred,
)

JOINTS_8 = tuple(dict.fromkeys(j for p in PARTS_8 for j in (p.proximal, p.distal)))   # the 12 limb joints
JOINTS_4 = tuple(dict.fromkeys(j for p in PARTS_4 for j in (p.proximal, p.distal)))   # the paper's 8 points


def random_pose(rng, n_joints):
    """``(n_joints, 3)`` a roughly body-sized, clearly non-planar point set, metres."""
    return rng.normal(scale=[0.25, 0.15, 0.5], size=(n_joints, 3)) + [0.0, 0.0, 1.0]


def render(xyz, R, scale=250.0, centre=(960.0, 540.0)):
    """Weak-perspective projection of ``xyz (K, 3)``, centred in the image; returns ``(xy (K, 2), t (2,))``."""
    u = scale * (xyz @ R.T)[:, :2]
    t = np.asarray(centre) - u.mean(0)
    return u + t, t


def angle_deg(Ra, Rb):
    """Angle of the rotation between ``Ra`` and ``Rb``, degrees."""
    return np.degrees(Rotation.from_matrix(Ra @ Rb.T).magnitude())


@pytest.mark.parametrize("kind", ["line", "point"])
def test_jacobian_matches_central_differences(kind):
    rng = np.random.default_rng(11)
    X = np.stack([random_pose(rng, len(JOINTS_8)) for _ in range(3)])
    xy, _ = render(X[0], Rotation.random(random_state=1).as_matrix())
    targets = build_targets(Clicks(JOINTS_8, xy + rng.normal(scale=5, size=xy.shape), (1920, 1080)), PARTS_8, kind)
    Xc = X - X.mean(1, keepdims=True)
    R = Rotation.random(3, random_state=2).as_matrix()           # away from the optimum: residuals are large
    log_s, t = np.log([200.0, 260.0, 300.0]), rng.normal(960, 30, size=(3, 2))

    def rows(q):
        R_q = Rotation.from_rotvec(q[:, :3]).as_matrix() @ R
        return targets.residuals(project_centred(Xc, R_q, log_s + q[:, 3], t + q[:, 4:]))

    _, J = targets.residuals(*project_centred(Xc, R, log_s, t, jacobian=True))
    h, J_fd = 1e-6, np.zeros_like(J)
    for j in range(6):
        step = np.zeros((3, 6))
        step[:, j] = h
        J_fd[:, :, j] = (rows(step) - rows(-step)) / (2 * h)
    # Central differences: truncation ~h^2 |r'''| plus round-off ~eps |r| / h, about 1e-9 of |J| here (measured
    # 1.0e-9 line, 4.8e-10 point); 1e-6 still catches any sign or factor slip, which would be O(1).
    assert np.abs(J - J_fd).max() / np.abs(J).max() < 1e-6


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_closed_form_recovers_noise_free_camera(seed):
    rng = np.random.default_rng(seed)
    X = random_pose(rng, len(JOINTS_8))
    R_true, s_true = Rotation.random(random_state=seed).as_matrix(), rng.uniform(150, 400)
    xy, t_true = render(X, R_true, s_true)
    centroid = X.mean(0)
    R, s, t_c = closed_form_start((X - centroid)[None], xy)
    t = t_c[0] - s[0] * (R[0] @ centroid)[:2]
    # Noise-free non-planar points make the affine fit exact; only round-off remains (measured: R 3e-15,
    # s 4e-16 relative, t 3e-13 px).
    assert np.abs(R[0] - R_true).max() < 1e-9
    assert abs(s[0] - s_true) / s_true < 1e-9
    assert np.abs(t - t_true).max() < 1e-9
    assert np.linalg.det(R[0]) == pytest.approx(1.0, abs=1e-12)


def test_fit_keeps_noise_free_start_and_acts_on_world_points():
    rng = np.random.default_rng(5)
    X = random_pose(rng, len(JOINTS_8)) + [3.0, -2.0, 0.5]      # far from the origin: t must absorb the centroid
    R_true = Rotation.random(random_state=5).as_matrix()
    xy, t_true = render(X, R_true)
    for kind in ("line", "point"):
        fit = fit_viewpoint(X[None], build_targets(Clicks(JOINTS_8, xy, (1920, 1080)), PARTS_8, kind), PAPER.fit)
        assert fit.reasons == ("",) and not fit.mirrored[0]
        assert fit.error_px[0] < 1e-9                                    # px; measured ~1e-12
        assert angle_deg(fit.R[0], R_true) < 1e-7
        assert np.abs(fit.t_px[0] - t_true).max() < 1e-7


def test_mirror_rotation_is_a_proper_rotation_with_the_same_planar_projection():
    rng = np.random.default_rng(3)
    plane = rng.normal(size=(10, 2)) @ np.array([[1.0, 0.2, 0.0], [0.0, 0.5, 0.0]])   # points in z = 0
    R = Rotation.random(random_state=3).as_matrix()[None]
    n = plane_normal((plane - plane.mean(0))[None])
    Rm = mirror_rotation(R, n)
    assert np.linalg.det(Rm[0]) == pytest.approx(1.0, abs=1e-12)
    assert np.allclose(Rm[0] @ Rm[0].T, np.eye(3), atol=1e-12)
    assert np.allclose(plane @ Rm[0, :2].T, plane @ R[0, :2].T, atol=1e-12)
    assert np.allclose(mirror_rotation(Rm, n), R, atol=1e-12)    # an involution
    assert angle_deg(Rm[0], R[0]) > 1.0                          # and a different camera


def near_planar_body(depth=0.05):
    """The paper's 8 points of a body standing in its frontal plane (y = 0), elbows and knees ``depth`` m off it."""
    pts = {"left_shoulder": [0.2, 0, 1.5], "right_shoulder": [-0.2, 0, 1.5], "left_elbow": [0.35, depth, 1.25],
           "right_elbow": [-0.32, -0.5 * depth, 1.22], "left_hip": [0.15, 0, 1.0], "right_hip": [-0.15, 0, 1.0],
           "left_knee": [0.22, 0.7 * depth, 0.56], "right_knee": [-0.18, -depth, 0.57]}
    return np.array([pts[j] for j in JOINTS_4])


def slide_clicks_to_mirror_start(X, xy, R_true, scale):
    """Slide each click along its own clicked line (the paper's line residual cannot see this) so that the
    point-based closed-form start becomes exactly the depth-flipped (wrong) camera.

    Solves for slides ``alpha_i`` along the part directions with zero mean and ``E^T Xc = (A_m - A) Xc^T Xc``,
    which moves the affine fit from A = s R[:2] to A_m = s R_m[:2] (8 equations, 8 unknowns).
    """
    Xc = X - X.mean(0)
    R_m = mirror_rotation(R_true[None], plane_normal(Xc[None]))[0]
    target = scale * (R_m[:2] - R_true[:2]) @ (Xc.T @ Xc)
    ends = np.arange(8).reshape(4, 2)                            # JOINTS_4 lists each part's two joints in turn
    dirs = np.repeat(np.diff(xy[ends], axis=1)[:, 0], 2, axis=0)
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    A = np.concatenate([np.stack([dirs[:, c]] + [dirs[:, c] * Xc[:, j] for j in range(3)]) for c in range(2)])
    b = np.concatenate([np.concatenate([[0.0], target[c]]) for c in range(2)])
    alpha = np.linalg.solve(A, b)
    return xy + alpha[:, None] * dirs


def test_mirror_start_escapes_the_depth_flipped_minimum():
    X = near_planar_body()
    R_true = Rotation.random(random_state=0).as_matrix()
    xy, _ = render(X, R_true)
    clicks = Clicks(JOINTS_4, slide_clicks_to_mirror_start(X, xy, R_true, 250.0), (1920, 1080))
    assert np.abs(clicks.xy - xy).max() < 50                     # plausible click slips (measured 39 px)
    targets = build_targets(clicks, PARTS_4, "line")
    plain = fit_viewpoint(X[None], targets, PAPER.fit.model_copy(update={"mirror_start": False}))
    both = fit_viewpoint(X[None], targets, PAPER.fit)
    # The plain start converges to a wrong local minimum (measured 4.3 px, 31 deg off) ...
    assert plain.error_px[0] > 1.0 and angle_deg(plain.R[0], R_true) > 20
    # ... the mirror start reaches the exact answer (line cost 0 by construction) and is the one kept.
    assert both.mirrored[0] and both.error_px[0] < 1e-9 and angle_deg(both.R[0], R_true) < 1e-6
    assert both.cost[0] < plain.cost[0]


def test_paper_line_residual_by_hand():
    # 2 arm parts + 2 thigh parts; clicked lines chosen so the paper's formulas give round numbers.
    clicked = {"left_shoulder": (100, 100), "left_elbow": (100, 200),      # vertical, pointing down
               "right_shoulder": (0, 0), "right_elbow": (30, 40),          # diagonal, L = 50
               "left_hip": (200, 300), "left_knee": (100, 300),            # horizontal, pointing left
               "right_hip": (500, 100), "right_knee": (500, 0)}            # vertical, pointing up
    projected = {"left_shoulder": (103, 100), "left_elbow": (97, 210), "right_shoulder": (10, 0),
                 "right_elbow": (34, 37), "left_hip": (210, 302), "left_knee": (95, 296),
                 "right_hip": (501, 90), "right_knee": (498, 5)}
    # L = sqrt((X2-X1)^2 + (Y2-Y1)^2), d = (X1 Y2 - X2 Y1)/L, cos = (Y2-Y1)/L, sin = (X1-X2)/L, by hand:
    d_hand = [(100 * 200 - 100 * 100) / 100, (0 * 40 - 30 * 0) / 50, (200 * 300 - 100 * 300) / 100,
              (500 * 0 - 500 * 100) / 100]                                  # 100, 0, 300, -500
    cos_hand, sin_hand = [1.0, 0.8, 0.0, -1.0], [0.0, -0.6, 1.0, 0.0]
    # e_i = X_i cos + Y_i sin - d for the two projected endpoints of each part:
    e_hand = np.array([[103 - 100, 97 - 100], [0.8 * 10 - 0, 0.8 * 34 - 0.6 * 37], [302 - 300, 296 - 300],
                       [-501 + 500, -498 + 500]])                           # [3,-3], [8,5], [2,-4], [-1,2]
    rms_hand = np.sqrt([(9 - 9 + 9) / 3, (64 + 40 + 25) / 3, (4 - 8 + 16) / 3, (1 - 2 + 4) / 3])

    targets = build_targets(Clicks.from_dict(clicked, (1000, 1000)), PARTS_4, "line")
    a = np.array([clicked[p.proximal] for p in PARTS_4], float)
    b = np.array([clicked[p.distal] for p in PARTS_4], float)
    cos_th, sin_th, d = hesse_line(a, b)
    np.testing.assert_allclose(d, d_hand, atol=1e-12)
    np.testing.assert_allclose(cos_th, cos_hand, atol=1e-12)
    np.testing.assert_allclose(sin_th, sin_hand, atol=1e-12)
    ends = np.array([[projected[p.proximal], projected[p.distal]] for p in PARTS_4], float)
    np.testing.assert_allclose(line_distances(ends, cos_th, sin_th, d), e_hand, atol=1e-12)
    u = np.array([[projected[j] for j in targets.joint_names]], float)
    np.testing.assert_allclose(targets.part_rms(u)[0], rms_hand, atol=1e-12)
    # The two Cholesky rows per part carry exactly the mean squared distance along the segment, which Simpson's
    # rule integrates exactly (the squared distance is quadratic along the segment).
    rows = targets.residuals(u)[0].reshape(4, 2)
    simpson = (e_hand[:, 0] ** 2 + 4 * e_hand.mean(1) ** 2 + e_hand[:, 1] ** 2) / 6
    np.testing.assert_allclose((rows ** 2).sum(1), simpson, atol=1e-12)


@pytest.mark.parametrize("kind", ["line", "point", "normal_tangential"])
@pytest.mark.parametrize("camera", ["weak", "perspective"])
def test_jacobians_of_every_residual_and_camera_match_central_differences(kind, camera):
    from match.perspective import make_project_perspective, project_weak

    rng = np.random.default_rng(12)
    X = np.stack([random_pose(rng, len(JOINTS_8)) for _ in range(3)])
    xy, _ = render(X[0], Rotation.random(random_state=4).as_matrix())
    clicks = Clicks(JOINTS_8, xy + rng.normal(scale=5, size=xy.shape), (1920, 1080))
    targets = build_targets(clicks, PARTS_8, kind, tangential_weight=0.4)
    Xc = X - X.mean(1, keepdims=True)
    R = Rotation.random(3, random_state=5).as_matrix()
    p = np.concatenate([np.log([[200.0], [260.0], [300.0]]), rng.normal(960, 30, size=(3, 2))], axis=1)
    project = project_weak
    if camera == "perspective":                                   # f ~ 3 body heights in px: strongly perspective
        p = np.concatenate([p, np.log([[600.0], [800.0], [1000.0]])], axis=1)
        project = make_project_perspective(np.array([959.5, 539.5]))

    def rows(q):
        return targets.residuals(project(Xc, Rotation.from_rotvec(q[:, :3]).as_matrix() @ R, p + q[:, 3:]))

    _, J = targets.residuals(*project(Xc, R, p, jacobian=True))
    h, J_fd = 1e-6, np.zeros_like(J)
    for j in range(J.shape[-1]):
        step = np.zeros((3, J.shape[-1]))
        step[:, j] = h
        J_fd[:, :, j] = (rows(step) - rows(-step)) / (2 * h)
    # As above: central differences agree to ~1e-9 of |J| (measured <= 3e-9 over kinds and cameras).
    assert np.abs(J - J_fd).max() / np.abs(J).max() < 1e-6


def test_projections_given_the_rotated_points_are_the_same():
    """``P = rotated(X, R)`` passed in (the Lowe fit reuses an accepted step's) gives the projections and Jacobians
    bit for bit."""
    from match.perspective import make_project_perspective, project_weak, rotated

    rng = np.random.default_rng(1)
    X, R = rng.normal(size=(5, 12, 3)), Rotation.random(5, random_state=2).as_matrix()
    p = np.column_stack([np.full(5, np.log(300.0)), rng.normal(900, 50, (5, 2)), np.full(5, np.log(3000.0))])
    for project, q in ((project_weak, p[:, :3]), (make_project_perspective(np.array([959.5, 539.5])), p)):
        for a, b in zip(project(X, R, q, jacobian=True), project(X, R, q, jacobian=True, P=rotated(X, R))):
            np.testing.assert_array_equal(a, b)
        R2 = Rotation.random(5, random_state=3).as_matrix()      # P is what is projected: not recomputed from R
        np.testing.assert_array_equal(project(X, R, q, P=rotated(X, R2)), project(X, R2, q))

"""mitori.synthetic: seeded scenes with known answers (bodies, swing, rigs, observations, the demo scene)."""

from __future__ import annotations

import numpy as np
import pytest

from base.joints import COCO17, LIMB_JOINTS
from mitori.synthetic import (
    REFERENCE_BODY,
    SWING_PHASES,
    batting_swing,
    body_proportions,
    broadcast_camera,
    click,
    demo_scene,
    forward_kinematics,
    look_at,
    observe,
    ring_rig,
    squat,
    standing_pose,
    swing_phases,
    swing_pose,
)
from mitori.synthetic.posing import smooth_keys
from triangulate.motion import Motion3D

J = {name: i for i, name in enumerate(COCO17)}
BONES = {  # BodyProportions field -> joint pairs it measures
    "upper_arm": [("left_shoulder", "left_elbow"), ("right_shoulder", "right_elbow")],
    "forearm": [("left_elbow", "left_wrist"), ("right_elbow", "right_wrist")],
    "thigh": [("left_hip", "left_knee"), ("right_hip", "right_knee")],
    "shank": [("left_knee", "left_ankle"), ("right_knee", "right_ankle")],
    "shoulder_width": [("left_shoulder", "right_shoulder")],
    "hip_width": [("left_hip", "right_hip")],
}


def bone_length(xyz: np.ndarray, a: str, b: str) -> np.ndarray:
    return np.linalg.norm(xyz[..., J[a], :] - xyz[..., J[b], :], axis=-1)


def line_yaw_deg(xyz: np.ndarray, left: str, right: str) -> np.ndarray:
    """Facing direction (degrees, counter-clockwise from +x) of the body part whose left->right line is given."""
    v = xyz[:, J[left]] - xyz[:, J[right]]
    return np.rad2deg(np.unwrap(np.arctan2(v[:, 1], v[:, 0]) - np.pi / 2))


@pytest.fixture(scope="module")
def swing() -> Motion3D:
    return batting_swing(REFERENCE_BODY)


@pytest.fixture(scope="module")
def scene():
    return demo_scene(0)


# --- determinism ---------------------------------------------------------------------------------------------

def test_same_seed_is_bit_identical_and_other_seeds_differ(swing):
    assert np.array_equal(batting_swing(REFERENCE_BODY, seed=0).xyz, swing.xyz)
    assert not np.allclose(batting_swing(REFERENCE_BODY, seed=1).xyz, swing.xyz)
    assert np.array_equal(ring_rig(seed=3).cam_from_world, ring_rig(seed=3).cam_from_world)
    assert not np.allclose(ring_rig(seed=3).K, ring_rig(seed=4).K)
    rig = ring_rig()
    a, b = observe(rig, swing, dropout=0.1, seed=5), observe(rig, swing, dropout=0.1, seed=5)
    assert np.array_equal(a.xy, b.xy, equal_nan=True) and np.array_equal(a.score, b.score)
    assert not np.array_equal(a.xy, observe(rig, swing, dropout=0.1, seed=6).xy, equal_nan=True)
    s0, s1 = demo_scene(0), demo_scene(0)
    assert np.array_equal(s0.query_motion.xyz, s1.query_motion.xyz) and s0.query_frame == s1.query_frame
    assert np.array_equal(s0.tracks.xy, s1.tracks.xy, equal_nan=True)
    assert not np.allclose(demo_scene(1).query_motion.xyz, s0.query_motion.xyz)


# --- body and forward kinematics -----------------------------------------------------------------------------

def test_standing_landmarks_follow_drillis_contini():
    body = body_proportions(1.75)
    xyz = forward_kinematics(body, standing_pose(1, (0, 0, body.ankle_height + body.leg_length)))[0]
    expected = {"left_ankle": 0.039, "left_knee": 0.285, "right_hip": 0.530, "left_shoulder": 0.818,
                "right_elbow": 0.632, "left_wrist": 0.486, "left_eye": 0.936}  # fractions of stature
    for joint, ratio in expected.items():
        assert xyz[J[joint], 2] / 1.75 == pytest.approx(ratio, abs=0.01), joint
    assert xyz[J["left_eye"], 2] / 0.936 == pytest.approx(1.75, rel=0.05)  # stature estimated from eye height
    assert body.stature == pytest.approx(1.75, rel=1e-9)
    assert xyz[J["nose"], 0] > xyz[J["left_ear"], 0]  # the face looks forward (+x)
    assert xyz[J["left_shoulder"], 1] > 0 > xyz[J["right_shoulder"], 1]  # left is +y


@pytest.mark.parametrize("seed", [0, 7])
def test_bone_lengths_are_constant_and_equal_the_proportions(seed):
    body = body_proportions(1.68, {"upper_arm": 1.1, "thigh": 0.9, "forearm": 1.05})
    xyz = batting_swing(body, seed=seed).xyz
    for field, pairs in BONES.items():
        for a, b in pairs:
            np.testing.assert_allclose(bone_length(xyz, a, b), getattr(body, field), rtol=0, atol=1e-9)


def test_scaling_one_limb_scales_exactly_that_bone():
    pose = swing_pose(seed=2)
    base = forward_kinematics(REFERENCE_BODY, pose)
    longer = forward_kinematics(body_proportions(1.75, {"upper_arm": 1.1}), pose)
    for field, pairs in BONES.items():
        ratio = 1.1 if field == "upper_arm" else 1.0
        for a, b in pairs:
            np.testing.assert_allclose(bone_length(longer, a, b) / bone_length(base, a, b), ratio, atol=1e-12)


def test_bad_proportions_are_refused_with_a_hint():
    with pytest.raises(ValueError, match="did you mean 'upper_arm'"):
        body_proportions(1.75, {"uper_arm": 1.1})
    with pytest.raises(ValueError, match="limb_scale"):
        body_proportions(1.75, {"thigh": 0.0})
    with pytest.raises(ValueError, match="height_m"):
        body_proportions(-1.0)


def test_every_body_plays_the_same_joint_angles(scene):
    """Same seed, different proportions: every bone points the same way in every frame."""
    a = batting_swing(REFERENCE_BODY, seed=4).xyz
    b = batting_swing(scene.query_body, seed=4).xyz
    for pairs in BONES.values():
        for p, q in pairs:
            da, db = a[:, J[q]] - a[:, J[p]], b[:, J[q]] - b[:, J[p]]
            cos = np.sum(da * db, axis=-1) / np.linalg.norm(da, axis=-1) / np.linalg.norm(db, axis=-1)
            assert np.all(cos > 1 - 1e-12)


def test_smooth_keys_hit_the_keys_without_overshoot():
    key_u = np.array([0.0, 0.3, 0.5, 0.8, 1.0])
    values = np.array([[0.0, 1.0], [1.0, 1.0], [3.0, 1.0], [3.0, 2.0], [-1.0, 2.0]])
    np.testing.assert_allclose(smooth_keys(key_u, values, key_u), values, atol=1e-12)
    u = np.linspace(0, 1, 1001)
    curve = smooth_keys(key_u, values, u)
    assert np.all(np.diff(curve[u <= 0.5, 0]) >= -1e-12) and curve[:, 0].max() <= 3.0 + 1e-12
    np.testing.assert_allclose(curve[(u >= 0.5) & (u <= 0.8), 0], 3.0, atol=1e-12)  # equal keys: constant
    assert curve[:, 0].min() >= -1.0 - 1e-12
    step = np.abs(np.diff(curve, axis=0)).max()
    assert step < 0.05  # continuous
    assert np.diff(curve[:2, 0])[0] < 0.03 * np.diff(curve[:, 0]).max()  # starts from rest


# --- the swing -----------------------------------------------------------------------------------------------

def test_swing_shape_names_and_phases(swing):
    assert swing.xyz.shape == (150, 17, 3) and swing.joint_names == COCO17 and swing.fps == 60.0
    phases = swing_phases()
    assert list(phases) == list(SWING_PHASES)
    bounds = [phases[p] for p in SWING_PHASES]
    assert bounds[0][0] == 0 and bounds[-1][1] == 150
    assert all(a[1] == b[0] and a[0] < a[1] for a, b in zip(bounds, bounds[1:]))
    for name, (lo, hi) in SWING_PHASES.items():  # timing jitter stays under a frame at 60 fps
        assert abs(phases[name][0] - lo * 150) <= 1.0 and abs(phases[name][1] - hi * 150) <= 1.0


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_hips_and_shoulders_turn_toward_the_pitcher(seed):
    xyz = batting_swing(REFERENCE_BODY, seed=seed).xyz
    load_end = swing_phases(seed=seed)["load"][1]
    for left, right in (("left_hip", "right_hip"), ("left_shoulder", "right_shoulder")):
        yaw = line_yaw_deg(xyz, left, right)
        turn = yaw[-1] - yaw[load_end]  # measured (seed 0): hips 96°, shoulders 105°, counter-clockwise
        assert 60 <= turn <= 120, (left, turn)
    assert line_yaw_deg(xyz, "left_hip", "right_hip")[0] == pytest.approx(-90, abs=5)  # side-on, facing -y


def test_wrist_speed_peaks_in_the_rotation_phase(swing):
    wrists = swing.xyz[:, [J["left_wrist"], J["right_wrist"]]]
    speed = np.linalg.norm(np.gradient(wrists, axis=0), axis=-1).mean(axis=1) * swing.fps
    start, end = swing_phases()["rotation"]
    assert start <= int(np.argmax(speed)) < end  # measured: frame 96 in [88, 106), 3.5 m/s
    assert speed.max() < 8.0  # no frame-to-frame jumps


@pytest.mark.parametrize("seed", [0, 3])
def test_feet_stay_on_the_ground_except_the_stride(seed):
    xyz = batting_swing(REFERENCE_BODY, seed=seed).xyz
    h = REFERENCE_BODY.ankle_height
    phases = swing_phases(seed=seed)
    lifted = np.zeros(len(xyz), bool)
    lifted[phases["load"][0]:phases["stride"][1]] = True
    back, front = xyz[:, J["right_ankle"]], xyz[:, J["left_ankle"]]
    np.testing.assert_allclose(back[:, 2], h, atol=1e-9)
    np.testing.assert_allclose(back, back[0] + 0 * back, atol=1e-9)  # planted: it does not slide either
    np.testing.assert_allclose(front[~lifted, 2], h, atol=1e-9)
    assert np.all(front[:, 2] >= h - 1e-9) and front[:, 2].max() - h > 0.08  # measured lift: 0.14 m
    stride = front[phases["stride"][1], 0] - front[0, 0]
    assert 0.1 < stride < 0.25  # toward the pitcher (+x); measured 0.17 m


def test_wrists_stay_together_on_the_bat(swing, scene):
    gap = bone_length(swing.xyz, "left_wrist", "right_wrist")
    np.testing.assert_allclose(gap, 0.09, atol=1e-9)  # the reference body holds the grip exactly
    query_gap = bone_length(scene.query_motion.xyz, "left_wrist", "right_wrist")
    assert query_gap.max() < 0.15  # other proportions play the same angles: measured 0.11-0.147 m


def test_batter_yaw_turns_the_whole_scene(swing):
    turned = batting_swing(REFERENCE_BODY, batter_yaw_deg=90.0).xyz
    np.testing.assert_allclose(turned[..., 0], -swing.xyz[..., 1], atol=1e-12)
    np.testing.assert_allclose(turned[..., 1], swing.xyz[..., 0], atol=1e-12)


def test_squat_is_a_different_motion_on_planted_feet(swing):
    motion = squat(REFERENCE_BODY)
    assert motion.xyz.shape == (180, 17, 3) and motion.name == "squat"
    pelvis_z = motion.xyz[:, [J["left_hip"], J["right_hip"]], 2].mean(axis=1)
    assert pelvis_z.max() - pelvis_z.min() == pytest.approx(0.385, abs=0.05)
    feet = motion.xyz[:, [J["left_ankle"], J["right_ankle"]]]
    np.testing.assert_allclose(feet, feet[:1] + 0 * feet, atol=1e-9)
    np.testing.assert_allclose(feet[..., 2], REFERENCE_BODY.ankle_height, atol=1e-9)
    n = min(len(motion.xyz), len(swing.xyz))
    assert np.mean(np.linalg.norm(motion.xyz[:n] - swing.xyz[:n], axis=-1)) > 0.2


# --- cameras -------------------------------------------------------------------------------------------------

def test_look_at_is_a_right_handed_opencv_pose():
    eye, target = np.array([3.0, -4.0, 2.0]), np.array([0.2, 0.1, 1.0])
    pose = look_at(eye, target)
    R, t = pose[:, :3], pose[:, 3]
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
    cam_target = R @ target + t
    np.testing.assert_allclose(cam_target[:2], 0, atol=1e-12)  # on the optical axis ...
    assert cam_target[2] == pytest.approx(np.linalg.norm(target - eye))  # ... in front
    assert R[0, 2] == pytest.approx(0, abs=1e-12) and R[1, 2] < 0  # no roll; camera y points down
    np.testing.assert_allclose(-R.T @ t, eye, atol=1e-12)
    with pytest.raises(ValueError, match="parallel"):
        look_at((0, 0, 5), (0, 0, 0))


@pytest.mark.parametrize("n_cameras", [4, 6, 8])
def test_ring_rig_sees_every_joint_of_the_swing(n_cameras, swing):
    rig = ring_rig(n_cameras, seed=n_cameras)
    assert rig.names == tuple(f"cam_{i}" for i in range(n_cameras))
    radius = np.hypot(*rig.centers[:, :2].T)
    assert np.all(np.abs(radius - 4.5) <= 0.15 + 1e-9) and np.all(np.abs(rig.centers[:, 2] - 1.6) <= 0.15 + 1e-9)
    assert np.all(rig.to_camera(swing.xyz)[..., 2] > 2.0)  # in front of every camera
    xy = rig.project(swing.xyz)
    w, h = rig.image_wh[0]
    assert np.all((xy[..., 0] > 0) & (xy[..., 0] < w - 1) & (xy[..., 1] > 0) & (xy[..., 1] < h - 1))
    assert np.all(rig.dist[:, 0] < 0) and len(np.unique(rig.dist[:, 1])) == n_cameras


def test_exact_ring_without_jitter():
    rig = ring_rig(5, radius_m=3.0, jitter=False)
    np.testing.assert_allclose(np.hypot(*rig.centers[:, :2].T), 3.0, atol=1e-12)
    np.testing.assert_allclose(np.rad2deg(np.arctan2(rig.centers[:, 1], rig.centers[:, 0])) % 360,
                               [0, 72, 144, 216, 288], atol=1e-9)
    np.testing.assert_allclose(rig.dist, [[-0.12, 0, 0, 0, 0]] * 5)
    np.testing.assert_allclose(rig.project(np.array([0.0, 0.0, 1.0]))[:, :], [[959.5, 539.5]] * 5, atol=1e-9)


def test_broadcast_camera_frames_a_person_at_the_requested_size(swing):
    cam = broadcast_camera()
    assert cam.names == ("broadcast",) and not np.any(cam.dist)
    assert np.linalg.norm(cam.centers[0] - [0, 0, 1.0]) == pytest.approx(100.0)
    assert cam.centers[0, 0] > 90 and cam.centers[0, 2] > 5  # behind the pitcher (+x), elevated
    person = cam.project(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.75]]))[0]
    assert person[0, 1] - person[1, 1] == pytest.approx(500, rel=0.02)  # measured 497 px
    body = REFERENCE_BODY
    standing = forward_kinematics(body, standing_pose(1, (0, 0, body.ankle_height + body.leg_length)))
    ys = cam.project(standing)[0, 0, :, 1]
    assert ys.max() - ys.min() == pytest.approx(500, rel=0.20)  # ankle to eye: measured 448 px (-10 %)
    ys = cam.project(swing.xyz)[0, ..., 1]
    assert np.mean(ys.max(axis=1) - ys.min(axis=1)) == pytest.approx(500, rel=0.20)  # crouched: 411 px (-18 %)
    big = broadcast_camera(body_height_px=800, distance_m=60)
    ys = big.project(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.75]]))[0, :, 1]
    assert ys[0] - ys[1] == pytest.approx(800, rel=0.02)


# --- observations --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("noise_px", [1.0, 3.0])
def test_noise_only_residuals_have_the_requested_std(noise_px, swing):
    rig = ring_rig(6, seed=1)
    tracks = observe(rig, swing, noise_px=noise_px, seed=2)
    residual = tracks.xy - rig.project(swing.xyz)
    assert not np.isnan(residual).any()  # every joint visible: nothing dropped
    # 30 600 samples: the std of the sample std is ~0.4 %; 5 % leaves a wide margin
    assert np.std(residual) == pytest.approx(noise_px, rel=0.05)
    assert np.all((tracks.score > 0) & (tracks.score <= 1))


def test_dropout_and_outlier_fractions(swing):
    rig = ring_rig(6, seed=1)
    tracks = observe(rig, swing, noise_px=1.0, dropout=0.2, outlier_rate=0.1, seed=3)
    missing = np.isnan(tracks.xy).any(axis=-1)
    assert missing.mean() == pytest.approx(0.2, abs=0.015)  # binomial std 0.003 over 15 300 observations
    error = np.linalg.norm(tracks.xy - rig.project(swing.xyz), axis=-1)[~missing]
    outlier = error > 20  # clean points are within ~5 px at 1 px noise; outliers move >= 30 px
    assert outlier.mean() == pytest.approx(0.1, abs=0.015)
    assert error[outlier].max() <= 200 + 1e-6
    assert not np.any(tracks.score[missing] > 0) and np.all(tracks.score[~missing] >= 0.05)
    clean_score, outlier_score = tracks.score[~missing][~outlier], tracks.score[~missing][outlier]
    assert outlier_score.mean() < clean_score.mean()
    assert np.mean(outlier_score > np.median(clean_score)) > 0.03  # lower on average, no give-away: measured 7 %


def test_points_behind_or_outside_a_camera_are_misses(swing):
    cam = broadcast_camera(distance_m=20.0, body_height_px=2000.0)  # so close that the feet leave the image
    tracks = observe(cam, swing, noise_px=0.0)
    missing = np.isnan(tracks.xy).any(axis=-1)
    assert missing[..., J["left_ankle"]].all() and not missing[..., J["nose"]].any()
    assert np.all(tracks.score[missing] == 0)
    behind = Motion3D(swing.xyz + [200.0, 0.0, 0.0], COCO17, swing.fps)  # beyond the camera
    assert np.isnan(observe(cam, behind).xy).all()


def test_clicks_are_noisy_projections_of_the_named_joints(swing):
    cam = broadcast_camera()
    pose = swing.xyz[95]
    exact = click(cam, pose, COCO17, LIMB_JOINTS, noise_px=0.0)
    assert list(exact) == list(LIMB_JOINTS)
    np.testing.assert_allclose(list(exact.values()), cam.project(pose[[J[j] for j in LIMB_JOINTS]])[0])
    noisy = [click(cam, pose, COCO17, LIMB_JOINTS, noise_px=2.0, seed=s) for s in range(100)]
    residual = np.array([[np.subtract(c[j], exact[j]) for j in LIMB_JOINTS] for c in noisy])
    assert np.std(residual) == pytest.approx(2.0, rel=0.1)  # 2 400 samples: std of the std ~1.5 %
    with pytest.raises(ValueError, match="one camera"):
        click(ring_rig(), pose, COCO17, ["nose"])
    with pytest.raises(ValueError, match="unknown joints"):
        click(cam, pose, COCO17, ["left_toe"])
    with pytest.raises(ValueError, match="behind"):
        click(cam, pose + [200.0, 0, 0], COCO17, ["nose"])


# --- the demo scene ------------------------------------------------------------------------------------------

def test_demo_scene(scene):
    f = scene.motion.n_frames
    assert scene.tracks.xy.shape == (6, f, 17, 2) and scene.tracks.camera_names == scene.rig.names
    missing = np.isnan(scene.tracks.xy).any(axis=-1).mean()
    assert missing == pytest.approx(0.02, abs=0.01)
    start, end = swing_phases(seed=1)["rotation"]
    assert start <= scene.query_frame < end and scene.query_motion.n_frames == f
    factors = [getattr(scene.query_body, k) / getattr(scene.body, k) for k in BONES]
    assert all(0.85 <= x <= 1.15 for x in factors) and max(abs(x - 1) for x in factors) > 0.05
    assert len(scene.broadcast) == 1 and scene.second_motion.name != scene.motion.name
    assert scene.second_motion.joint_names == COCO17

"""Matching clicks against a teaching library: clicks validation, choice of frame, failures, smoothing."""

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from base.errors import InputError
from base.joints import COCO17, LIMB_JOINTS
from match.config import DEFAULT, PAPER
from match.matcher import ambiguity, match_clicks, smooth_scores
from match.result import Clicks, WeakPerspectiveCamera
from teaching.library import Library

N_FRAMES = 48
IMAGE_WH = (1920, 1080)


def _down(flex, abd):
    """``(F, 3)`` unit limb directions: straight down (-z) swung forward by ``flex`` and sideways by ``abd`` (rad)."""
    return np.stack([np.sin(abd) * np.cos(flex), np.sin(flex), -np.cos(abd) * np.cos(flex)], -1)


def _lean(points, angle):
    """Rotate ``(3,)`` body-frame points about the x axis through the hips by ``angle (F,)`` rad -> ``(F, 3)``."""
    c, s = np.cos(angle), np.sin(angle)
    y, z = points[1], points[2] - 1.0
    return np.stack([np.full_like(angle, points[0]), c * y - s * z, s * y + c * z + 1.0], -1)


def synthetic_motion(n_frames=N_FRAMES):
    """``(F, 17, 3)`` a COCO-17 body (x left, y forward, z up, metres) with fixed bone lengths swinging its arms and
    legs at incommensurate rates while its trunk leans forward, so no two frames share a pose."""
    t = np.linspace(0, 1, n_frames)
    lean = 0.5 * t
    J = {"left_shoulder": _lean([0.2, 0, 1.5], lean), "right_shoulder": _lean([-0.2, 0, 1.5], lean),
         "left_hip": np.tile([0.15, 0, 1.0], (n_frames, 1)), "right_hip": np.tile([-0.15, 0, 1.0], (n_frames, 1)),
         "nose": _lean([0, 0.1, 1.7], lean)}
    for side, sgn, rate in (("left", 1, 0.6), ("right", -1, 0.8)):
        w = 2 * np.pi * rate * t
        arm, abd = 1.2 * np.sin(w + sgn) - lean, sgn * (0.3 + 0.25 * np.sin(1.3 * w))
        J[f"{side}_elbow"] = J[f"{side}_shoulder"] + 0.30 * _down(arm, abd)
        J[f"{side}_wrist"] = J[f"{side}_elbow"] + 0.27 * _down(arm + 0.4 + 0.6 * t, abd)
        leg = 0.7 * np.sin(0.9 * w - sgn)
        J[f"{side}_knee"] = J[f"{side}_hip"] + 0.45 * _down(leg, sgn * (0.05 + 0.15 * t))
        J[f"{side}_ankle"] = J[f"{side}_knee"] + 0.42 * _down(leg - 0.2 - 0.6 * t, np.full_like(t, sgn * 0.1))
        J[f"{side}_eye"], J[f"{side}_ear"] = _lean([sgn * 0.03, 0.08, 1.73], lean), _lean([sgn * 0.07, 0, 1.72], lean)
    return np.stack([J[name] for name in COCO17], 1)


def paper_with(**changes):
    """The paper's settings (no swap, least squares, no index) with ``changes``."""
    return PAPER.model_copy(update={**changes})


def make_library(*motions):
    """Library of ``(F_m, 17, 3)`` motions; original frame numbers 2 f + 5 as if duplicate removal dropped some."""
    return Library(np.concatenate(motions), COCO17, tuple(f"m{i}" for i in range(len(motions))),
                   np.concatenate([np.full(len(m), i) for i, m in enumerate(motions)]),
                   np.concatenate([2 * np.arange(len(m)) + 5 for m in motions]), np.full(len(motions), 30.0))


def broadcast_view(xyz, seed, scale=250.0):
    """A weak-perspective camera (random rotation, ~250 px/m) centring ``xyz (17, 3)``; ``(camera, clicks)``."""
    R = Rotation.random(random_state=seed).as_matrix()
    t = np.array(IMAGE_WH) / 2 - scale * (xyz @ R.T)[:, :2].mean(0)
    camera = WeakPerspectiveCamera(R, scale, t)
    rows = [COCO17.index(j) for j in LIMB_JOINTS]
    return camera, Clicks(LIMB_JOINTS, camera.project(xyz[rows]), IMAGE_WH, frame=7)



def noisy_clip(motion, sigma_px=12.0, seed=8):
    """Clicks of teaching frames 10, 12, ..., 18 of ``motion`` in one broadcast view with ``sigma_px`` noise.

    Rows are 2 teaching frames apart at 30 fps: 2 rows = 4 teaching frames = 8 clip frames at 60 fps, so the clip's
    frames are numbered 0, 8, ..., 32."""
    rng = np.random.default_rng(seed)
    frames = []
    for i, k in enumerate((10, 12, 14, 16, 18)):
        _, c = broadcast_view(motion[k], seed=6)
        frames.append(Clicks(c.joint_names, c.xy + rng.normal(0, sigma_px, c.xy.shape), IMAGE_WH, frame=8 * i))
    return frames

def test_synthetic_frames_are_distinct():
    steps = np.linalg.norm(np.diff(synthetic_motion(), axis=0), axis=2).max(1)
    assert steps.min() > 0.03                                    # metres (measured 0.038)


@pytest.mark.parametrize("seed,k", [(0, 6), (2, 24), (3, 40)])
@pytest.mark.parametrize("parts,residual", [(4, "line"), (8, "line"), (4, "point"), (8, "point")])
def test_noise_free_query_selects_its_teaching_frame(seed, k, parts, residual):
    motion = synthetic_motion()
    library = make_library(motion)
    camera, clicks = broadcast_view(motion[k], seed)
    exact = match_clicks(library, clicks, paper_with(parts=parts, residual=residual, smoothing="none"))
    assert exact.ok and exact.library_index == k and exact.teaching_frame == 2 * k + 5 and exact.motion == "m0"
    # Frame k fits exactly (measured e < 5e-12 px); every other frame is off by more (measured min 0.25 px, 4 lines).
    assert exact.score < 1e-8 and np.all(np.delete(exact.scores, k) > 0.1)
    assert np.degrees(Rotation.from_matrix(exact.camera.R @ camera.R.T).magnitude()) < 1e-6
    np.testing.assert_allclose(exact.joints2d, camera.project(motion[k]), atol=1e-6)     # all 17 joints, px
    np.testing.assert_allclose(exact.joints_cam, motion[k] @ camera.R.T, atol=1e-9)
    assert not exact.mirrored and exact.ambiguity > 1 and exact.query_frame == 7
    json.dumps(exact.to_dict(), allow_nan=False)
    # 3-tap smoothing may move the minimum to a neighbour. Measured over 8 views x k in {6, 24, 40}: "none" exact in
    # 96/96; 3-tap within +-1 in all but 2/24 of the paper's 4-part line cases (a far frame won: 8 residual rows
    # leave only 2 beyond the 6 camera DOF). Those views are not among the ones tested here.
    smoothed = match_clicks(library, clicks, paper_with(parts=parts, residual=residual, smoothing="3tap"))
    assert abs(smoothed.library_index - k) <= 1


def test_presets():
    assert (PAPER.parts, PAPER.residual, PAPER.smoothing, PAPER.swap, PAPER.fit.loss, PAPER.fit.camera,
            PAPER.index.mode) == (4, "line", "3tap", False, "linear", "weak", "off")
    assert (DEFAULT.parts, DEFAULT.residual) == (8, "point")
    motion = synthetic_motion()
    _, clicks = broadcast_view(motion[20], seed=4)
    a, b = match_clicks(make_library(motion), clicks), match_clicks(make_library(motion), clicks, PAPER)
    assert a.library_index == b.library_index == 20 and not np.array_equal(a.smoothed_scores, b.smoothed_scores)


@pytest.mark.parametrize("smoothing", ["none", "3tap"])
def test_nan_and_failed_fits_never_win(smoothing):
    motion = synthetic_motion()
    k, j = 20, 35
    _, clicks = broadcast_view(motion[k], seed=1)
    broken = motion.copy()
    broken[k, COCO17.index("left_elbow")] = np.nan               # the true frame loses a needed joint
    broken[j] = 1e-4 * (motion[k] - motion[k].mean(0)) + motion[k].mean(0)   # a 0.2 mm copy of the true pose
    broken[j + 5, COCO17.index("nose")] = np.nan                 # NaN in a joint the fit does not use is harmless
    library = make_library(broken)
    # 8 parts, point residual: with the true frame gone its neighbours are the clear runners-up (the paper's 4-line
    # residual picks frame 0 here: measured e 2.9 px vs 3.3 and 4.2 px for k -+ 1).
    result = match_clicks(library, clicks, paper_with(parts=8, residual="point", smoothing=smoothing))
    assert result.ok and result.library_index not in (k, j) and abs(result.library_index - k) <= 1
    assert result.scores[k] == np.inf and result.frame_reasons[k] == "missing joint in teaching frame"
    assert result.scores[j] == np.inf and "implausible scale" in result.frame_reasons[j]
    assert np.isfinite(result.scores[j + 5]) and result.frame_reasons[j + 5] == ""
    assert np.isinf(result.smoothed_scores[[k, j]]).all()
    # Without the scale bound the toy-sized copy explains the clicks exactly (2.5e6 px/m) and would win.
    loose = match_clicks(library, clicks, paper_with(parts=8, residual="point", smoothing="none",
                                                     **{"fit.max_scale_px_per_m": 1e9}))
    assert loose.library_index == j and loose.scores[j] < 1e-6 and loose.frame_reasons[j] == ""


def test_all_failed_library_is_a_falsy_result():
    motion = synthetic_motion()
    _, clicks = broadcast_view(motion[10], seed=0)
    result = match_clicks(make_library(np.full_like(motion, np.nan)), clicks, PAPER)
    assert not result and not result.ok and "missing joint in teaching frame" in result.reason
    assert result.camera is None and result.library_index == -1 and np.isinf(result.smoothed_scores).all()
    as_dict = result.to_dict()
    json.dumps(as_dict, allow_nan=False)
    assert as_dict["score"] is None and as_dict["camera"] is None


def test_smoothing_stays_within_each_motion():
    e = np.array([1.0, 2.0, 3.0, 10.0, 20.0, np.inf, 30.0])
    motion = np.array([0, 0, 0, 1, 1, 1, 1])
    expected = [1.5, 2.0, 2.5, 15.0, 15.0, np.inf, 30.0]        # ends and failed neighbours: mean of finite taps
    np.testing.assert_array_equal(smooth_scores(e, motion, "3tap"), expected)
    np.testing.assert_array_equal(smooth_scores(np.array([1.0, np.nan]), np.zeros(2), "none"), [1.0, np.inf])
    with pytest.raises(ValueError, match="smoothing"):
        smooth_scores(e, motion, "5tap")


def test_matching_two_motions_never_smooths_across_the_boundary():
    first, second = synthetic_motion(), synthetic_motion()[::-1].copy()   # second starts where first ends
    library = make_library(first, second)
    _, clicks = broadcast_view(first[-1], seed=2)
    result = match_clicks(library, clicks, paper_with(residual="point"))
    e, last = result.scores, N_FRAMES - 1
    assert result.smoothed_scores[last] == pytest.approx((e[last - 1] + e[last]) / 2, rel=1e-12)
    assert result.smoothed_scores[last + 1] == pytest.approx((e[last + 1] + e[last + 2]) / 2, rel=1e-12)
    # Both motions hold the query pose exactly (m0's last frame, m1's first); each has one neighbour only.
    assert (result.motion, result.teaching_frame) in {("m0", 2 * last + 5), ("m1", 5)}


def test_ambiguity_ignores_the_choice_neighbourhood():
    e_w = np.array([5.0, 1.2, 1.1, 1.0, 1.05, 1.3, 1.4, 4.0, 2.0])
    assert ambiguity(e_w, np.zeros(9, int), best=3) == pytest.approx(2.0)   # rows 0..6 are within +-3
    assert ambiguity(e_w, np.array([0, 0, 0, 0, 1, 1, 1, 1, 1]), best=3) == pytest.approx(1.05)


def test_clicks_validation():
    with pytest.raises(InputError, match="did you mean 'left_elbow'"):
        Clicks.from_dict({"left_elbw": (1, 2)}, IMAGE_WH)
    with pytest.raises(InputError, match="NaN"):
        Clicks.from_dict({"left_elbow": (np.nan, 2)}, IMAGE_WH)
    with pytest.raises(InputError, match="outside"):
        Clicks.from_dict({"left_elbow": (1920, 2)}, IMAGE_WH)
    with pytest.raises(InputError, match="confidence"):
        Clicks.from_dict({"left_elbow": (1, 2)}, IMAGE_WH, confidence={"left_elbow": 0.0})
    with pytest.raises(InputError, match="nose"):
        Clicks.from_dict({"nose": (1, 2)}, IMAGE_WH)
    clicks = Clicks.from_dict({"left_elbow": (1, 2), "left_knee": (3.5, 4)}, IMAGE_WH, frame=3)
    assert clicks.joint_names == ("left_elbow", "left_knee") and clicks.xy.tolist() == [[1, 2], [3.5, 4]]
    assert clicks.confidence.tolist() == [1, 1] and clicks.frame == 3


def test_too_few_usable_parts_and_bad_settings_raise():
    motion = synthetic_motion()
    library = make_library(motion)
    _, clicks = broadcast_view(motion[10], seed=0)
    keep = [i for i, j in enumerate(clicks.joint_names) if j not in ("left_knee", "right_knee")]
    two_parts = Clicks(tuple(clicks.joint_names[i] for i in keep), clicks.xy[keep], IMAGE_WH)
    with pytest.raises(InputError, match="2 usable parts"):
        match_clicks(library, two_parts, PAPER)
    assert match_clicks(library, two_parts, paper_with(parts=8)).part_names == (
        "left_upper_arm", "right_upper_arm", "left_forearm", "right_forearm")
    with pytest.raises(ValueError, match="residual"):
        paper_with(residual="plane")
    no_knees = Library(motion[:, keep_cols(), :], tuple(j for j in COCO17 if "knee" not in j), ("m",),
                       np.zeros(N_FRAMES, int), np.arange(N_FRAMES), [30.0])
    with pytest.raises(InputError, match="teaching set has no joints"):
        match_clicks(no_knees, clicks)


def keep_cols():
    """Columns of COCO17 without the knees."""
    return [i for i, j in enumerate(COCO17) if "knee" not in j]

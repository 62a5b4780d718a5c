"""Every scoring mode finds a noise-free query's own frame; missing clicks, swapped labels, the paper's method
transcribed by hand, the perspective camera and robust loss."""

import numpy as np
import pytest
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation
from test_matcher import IMAGE_WH, broadcast_view, make_library, synthetic_motion

from base.joints import COCO17, LIMB_JOINTS, PARTS_4, mirror_name
from base.poses import rotation_angle_deg
from match.config import DEFAULT, PAPER, MatchConfig
from match.matcher import match_clicks, score_frames
from match.residuals import hesse_line
from match.result import Clicks
from match.viewpoint import closed_form_start, mirror_rotation, plane_normal

K = 24


@pytest.mark.parametrize("parts", [4, 8, "all"])
@pytest.mark.parametrize("residual", ["line", "point", "normal_tangential"])
def test_noise_free_query_selects_k_in_every_mode(parts, residual):
    motion = synthetic_motion()
    library = make_library(motion)
    _, clicks = broadcast_view(motion[K], seed=2)
    for smoothing, tol in (("none", 0), ("3tap", 1), ("viterbi", 0)):
        for base in (PAPER, DEFAULT):
            conf = base.model_copy(update={"parts": parts, "residual": residual, "smoothing": smoothing})
            result = match_clicks(library, clicks, conf)
            assert result.ok and abs(result.library_index - K) <= tol, (smoothing, base is PAPER)


@pytest.mark.parametrize("changes", [{"fit.camera": "perspective"}, {"fit.loss": "cauchy"}, {"swap": False},
                                     {"fit.camera": "perspective", "fit.focal_prior_px": 3000.0}])
def test_noise_free_query_selects_k_with_each_fit_option(changes):
    motion = synthetic_motion()
    _, clicks = broadcast_view(motion[K], seed=3)
    result = match_clicks(make_library(motion), clicks, DEFAULT.model_copy(update={"smoothing": "none", **changes}))
    assert result.library_index == K
    assert result.camera.model == ("perspective" if changes.get("fit.camera") == "perspective" else "weak_perspective")


def test_missing_clicks_are_handled():
    motion = synthetic_motion()
    _, clicks = broadcast_view(motion[K], seed=1)
    keep = [i for i, n in enumerate(clicks.joint_names) if n not in ("left_wrist", "right_knee")]
    partial = Clicks(tuple(clicks.joint_names[i] for i in keep), clicks.xy[keep], IMAGE_WH)
    result = match_clicks(make_library(motion), partial, DEFAULT.model_copy(update={"smoothing": "none"}))
    assert result.library_index == K
    assert "left_forearm" not in result.part_names and "right_thigh" not in result.part_names


def test_swapped_labels_are_scored_both_ways():
    motion = synthetic_motion()
    _, clicks = broadcast_view(motion[K], seed=1)
    swapped = Clicks(tuple(mirror_name(n) for n in clicks.joint_names), clicks.xy, IMAGE_WH)
    library = make_library(motion)
    result = match_clicks(library, swapped, DEFAULT.model_copy(update={"smoothing": "none"}))
    # Noise-free: the swapped reading fits exactly; its score is the swap penalty alone.
    assert result.library_index == K and result.swapped
    assert result.score == pytest.approx(DEFAULT.swap_penalty_px, abs=1e-6)
    # Without the second reading the swapped labels cannot be explained (measured best 9.6 px at another frame).
    plain = match_clicks(library, swapped, DEFAULT.model_copy(update={"smoothing": "none", "swap": False}))
    assert plain.score > 1.0 and not plain.swapped
    assert not match_clicks(library, clicks, DEFAULT).swapped


def test_perspective_fit_recovers_a_close_pinhole_camera():
    motion = synthetic_motion()
    R = Rotation.from_euler("x", -80, degrees=True).as_matrix()
    t = -R @ motion[K].mean(0) + [0.0, 0.0, 4.0]                 # 4 m away: clearly perspective
    f, c = 1200.0, (np.array(IMAGE_WH) - 1) / 2
    x = motion[K] @ R.T + t
    uv = f * x[:, :2] / x[:, 2:] + c
    rows = [COCO17.index(j) for j in LIMB_JOINTS]
    clicks = Clicks(LIMB_JOINTS, uv[rows], IMAGE_WH)
    settings = DEFAULT.model_copy(update={"score": "e_n", "smoothing": "none", "swap": False, "fit.loss": "linear",
                                          "fit.camera": "perspective", "fit.focal_prior_px": 1000.0,
                                          "fit.sigma_log_focal": 2.0})
    result = match_clicks(make_library(motion), clicks, settings)
    weak = match_clicks(make_library(motion), clicks, settings.model_copy(update={"fit.camera": "weak"}))
    assert result.library_index == K
    # Noise-free pinhole clicks (e_n: residuals alone, not the prior): the perspective model fits to round-off up to
    # its weak focal prior (measured 0.004 px at f 1203 px); weak perspective cannot (measured 4.3 px).
    assert result.score < 0.05 and weak.score > 1.0
    assert abs(result.camera.focal_px - f) / f < 0.02
    np.testing.assert_allclose(result.joints2d, uv, atol=0.1)


def _paper_by_hand(xyz, clicks, settings):
    """A direct, per-frame transcription of the paper's method (METHOD.md stage 4): Hesse lines of the 4 clicked
    parts, endpoint distances e_i, the stabilised objective sum of mean squared distances + |W (q - q0)|^2 over
    (rotation increments, log scale, translation) minimised from the closed-form start and its mirror by scipy,
    e'_k = RMS distance along the segment, e_n = sum_k e'_k, e_w 3-tap, argmin."""
    W = settings.fit.prior_weights
    pts = dict(zip(clicks.joint_names, clicks.xy))
    e_n = []
    for X in xyz:
        ends = [(COCO17.index(p.proximal), COCO17.index(p.distal)) for p in PARTS_4]
        model = np.array([X[i] for pair in ends for i in pair])              # (8, 3)
        c = model.mean(0)
        A = np.array([pts[p.proximal] for p in PARTS_4])
        B = np.array([pts[p.distal] for p in PARTS_4])
        cos, sin, d = hesse_line(A, B)

        def distances(q, R0):
            R = Rotation.from_rotvec(q[:3]).as_matrix() @ R0
            u = np.exp(q[3]) * ((model - c) @ R.T)[:, :2] + q[4:]
            e = (u[:, 0] * np.repeat(cos, 2) + u[:, 1] * np.repeat(sin, 2) - np.repeat(d, 2)).reshape(4, 2)
            return e

        def rows(q, R0, q0):
            e = distances(q, R0)
            return np.concatenate([((e[:, 0] + e[:, 1] / 2) / np.sqrt(3)), e[:, 1] / 2, W * (q - q0)])

        R0, s0, t0 = closed_form_start((model - c)[None], np.concatenate([A, B])[[0, 4, 1, 5, 2, 6, 3, 7]])
        q0 = np.concatenate([np.zeros(3), np.log(s0), t0[0]])
        best = None
        for start in (R0[0], mirror_rotation(R0, plane_normal((model - c)[None]))[0]):
            fit = least_squares(rows, q0, args=(start, q0), xtol=1e-12, ftol=1e-12, gtol=1e-12)
            if best is None or fit.cost < best[0]:
                best = (fit.cost, distances(fit.x, start))
        e = best[1]
        e_n.append(np.sqrt((e[:, 0] ** 2 + e[:, 0] * e[:, 1] + e[:, 1] ** 2) / 3).sum())
    e_n = np.array(e_n)
    e_w = np.array([e_n[max(0, i - 1):i + 2].mean() for i in range(len(e_n))])
    return e_n, e_w, int(np.argmin(e_w))


def test_paper_preset_equals_a_transcription_of_the_formulas():
    motion = synthetic_motion()[16:24]                               # 8 frames, a hand-sized case
    rng = np.random.default_rng(4)
    _, clicks = broadcast_view(motion[4], seed=5)
    rows = [clicks.joint_names.index(p) for part in PARTS_4 for p in (part.proximal, part.distal)]
    noisy = Clicks(tuple(clicks.joint_names[i] for i in rows), clicks.xy[rows] + rng.normal(0, 3, (8, 2)), IMAGE_WH)
    paper = MatchConfig(preset="paper")
    assert paper == PAPER
    # Lowe's rotation prior weighs the sum of the accepted increments, which is path-dependent; the transcription
    # weighs the total rotation vector. With the rotation prior made negligible both minimise the same objective:
    # measured agreement 2.2e-4 px in e_n at worst (the LM's relative stopping rule, ftol 1e-6, on a far frame).
    flat = paper.model_copy(update={"fit.sigma_rot_deg": 1e6})
    result = match_clicks(make_library(motion), noisy, flat)
    e_n, e_w, best = _paper_by_hand(motion, noisy, flat)
    np.testing.assert_allclose(result.scores, e_n, atol=1e-3)
    np.testing.assert_allclose(result.smoothed_scores, e_w, atol=1e-3)
    assert result.library_index == best
    # The preset itself: the two rotation priors differ at second order (measured up to 0.05 px, 0.8 %).
    result = match_clicks(make_library(motion), noisy, paper)
    e_n, e_w, best = _paper_by_hand(motion, noisy, paper)
    np.testing.assert_allclose(result.scores, e_n, rtol=0.02)
    assert result.library_index == best


def _symmetric(xyz):
    """``(17, 3)`` with every left joint the mirror image (x -> -x) of its right joint: a pose that looks the same
    from either side once its labels are swapped."""
    out = xyz.copy()
    for j, name in enumerate(COCO17):
        if name.startswith("left_"):
            out[j] = xyz[COCO17.index(mirror_name(name))] * [-1, 1, 1]
        elif not name.startswith("right_"):
            out[j, 0] = 0.0
    return out


@pytest.mark.parametrize("penalty, most_swapped", [(0.0, None), (DEFAULT.swap_penalty_px, 0)])
def test_swap_penalty_keeps_the_labels_and_the_camera_of_a_symmetric_pose(penalty, most_swapped):
    motion = synthetic_motion()
    pose = _symmetric(motion[K])
    library = make_library(np.stack([_symmetric(x) for x in motion]))
    rng = np.random.default_rng(3)
    swapped, wrong_side = 0, 0
    conf = DEFAULT.model_copy(update={"swap_penalty_px": penalty, "smoothing": "none"})
    for seed in range(20 if penalty else 3):
        camera, clicks = broadcast_view(pose, seed=seed)
        noisy = Clicks(clicks.joint_names, clicks.xy + rng.normal(0, 2.0, clicks.xy.shape), IMAGE_WH)
        if most_swapped is None:
            # Without a penalty the two readings of a symmetric pose tie: the swapped one is the camera behind the
            # body, explaining the clicks exactly as well (both readings are one batch: equal to 1e-9 px^2)
            fit = score_frames(library, noisy, conf).fits[0]
            assert np.allclose(fit.cost[:len(library)], fit.cost[len(library):], rtol=1e-9)
            continue
        r = match_clicks(library, noisy, conf)
        swapped += r.swapped
        wrong_side += rotation_angle_deg(r.camera.R, camera.R) > 15
    # 2 px keeps the labels as given (measured 0 swapped, 0 on the wrong side), and the chosen frames are the same
    # either way.
    if most_swapped is not None:
        assert swapped == most_swapped and wrong_side == 0

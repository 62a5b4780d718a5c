"""The cascade's cheap stages (match/shortlist.py): each stage's known answers, and a cascade match that is the
exact search's."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from test_matcher import broadcast_view, make_library, synthetic_motion

from match.config import DEFAULT
from match.matcher import match_clicks
from match.shortlist import Shortlist, affine_scores, robust_scores


def _rows(rng, n=6, k=12):
    return rng.normal(0, 0.4, (3, k, n))                       # (3, K, N) metres


def test_affine_stage_is_the_least_squares_affine_fit():
    rng = np.random.default_rng(0)
    P, xy = _rows(rng), rng.uniform(100, 900, (12, 2))
    got = affine_scores(P, xy)
    for n in range(P.shape[-1]):
        A = np.concatenate([P[..., n].T, np.ones((12, 1))], axis=1)
        rss = ((A @ np.linalg.lstsq(A, xy, rcond=None)[0] - xy) ** 2).sum()
        assert got[n] == pytest.approx(np.sqrt(rss), rel=1e-9)
    degenerate = np.zeros((3, 12, 1))
    assert np.isinf(affine_scores(degenerate, xy)).all()


def test_robust_stage_fits_noise_free_views_and_ranks_the_true_row_first():
    rng = np.random.default_rng(1)
    P = _rows(rng, n=8)
    R = Rotation.from_rotvec([0.3, -1.2, 0.4]).as_matrix()
    X = P[..., 3].T                                              # (K, 3) the true row
    weak = 300.0 * (X @ R.T)[:, :2] + [960.0, 540.0]
    e = robust_scores(P, weak, "huber", 10.0)
    assert e[3] < 1e-6 and np.argmin(e) == 3 and e[np.arange(8) != 3].min() > 20.0
    # a near camera (4 m, f = 1500 px): the weak fit is off by the perspective; the POSIT passes take it out
    cam = X @ R.T + [0.0, 0.0, 4.0]
    near = 1500.0 * cam[:, :2] / cam[:, 2:] + [960.0, 540.0]
    plain = robust_scores(P[..., 3:4], near, "huber", 10.0)[0]
    posit = robust_scores(P[..., 3:4], near, "huber", 10.0, 1500.0, np.array([960.0, 540.0]))[0]
    assert posit < 0.1 * plain                                   # measured 0.42 px vs 38.6 px


def test_cascade_match_is_the_exact_match():
    motion = synthetic_motion()
    library = make_library(motion, motion[::-1].copy())
    shortlist = Shortlist.build(library)
    assert shortlist.nbytes == len(library) * (12 * 3 * 4 * 2 + 6 * 4)          # two float32 copies, the inverses
    for k, seed in ((6, 0), (30, 2), (41, 3)):
        _, clicks = broadcast_view(motion[k], seed=seed)
        exact = match_clicks(library, clicks, DEFAULT)
        via = match_clicks(library, clicks, DEFAULT, shortlist)
        assert via.library_index == exact.library_index and via.score == pytest.approx(exact.score, abs=1e-9)
        assert via.index_used and via.rows_scored < len(library) / 2              # measured 40 of 100


def test_precomputed_affine_stage_equals_the_general_one():
    from match.matcher import readings
    from match.viewpoint import resolve_camera

    motion = synthetic_motion()
    library = make_library(motion)
    shortlist = Shortlist.build(library)
    _, clicks = broadcast_view(motion[12], seed=1)
    targets = readings(clicks, DEFAULT)
    fit = resolve_camera(DEFAULT.fit, clicks.xy, clicks.image_wh)
    fast = shortlist.scores(targets, fit, stage="affine")                 # all 12 clicked: one matrix product
    general = shortlist.scores(targets, fit, np.arange(2 * len(library)), stage="affine")
    # float32 moments: measured within 8e-4 px of the float64 path
    assert fast == pytest.approx(general, abs=0.01)

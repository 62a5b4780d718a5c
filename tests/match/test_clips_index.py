"""Clips matched jointly (Viterbi), the coarse index and its cache."""

from pathlib import Path

import numpy as np
import pytest
from test_matcher import IMAGE_WH, broadcast_view, make_library, noisy_clip, synthetic_motion

from match.clip import best_path, match_clip, transition_cost
from match.config import DEFAULT, IndexConfig, ViterbiConfig
from match.index import CoarseIndex, cache_dir, cache_path, load_index, load_or_build, save_index
from match.matcher import match_clicks, readings
from match.result import Clicks
from mitori.synthetic.broadcast import held_out_scene, make_query
from teaching.library import Library


def test_transition_cost_respects_time_order_motions_and_the_frame_rate():
    motion = synthetic_motion(10)
    library = make_library(motion, motion)                           # frame_index 2 f + 5, two motions
    cost = transition_cost(library, np.array([2]), np.arange(20), dq=4, clip_fps=60.0,
                           options=ViterbiConfig(jump_px=1.0, slack_frames=0.0, speed_tolerance=0.0))
    # teaching fps 30, clip 60: 4 clip frames = 2 teaching frames = one library row ahead (frames step by 2).
    assert cost[0, 3] == 0 and cost[0, 4] == 2.0 and cost[0, 2] == 2.0
    assert np.isinf(cost[0, :2]).all() and np.isinf(cost[0, 10:]).all()   # backwards; the other motion


def test_viterbi_path_follows_the_clip():
    e = np.full((3, 20), 10.0)
    e[0, 4], e[1, 6], e[2, 8] = 1.0, 1.0, 1.0
    e[1, 15] = 0.0                                                    # a lone better frame far off the path
    library = make_library(synthetic_motion(20))
    path = best_path(library, e, [0, 4, 8], 60.0, ViterbiConfig(jump_px=5.0))
    assert path.tolist() == [4, 6, 8]
    assert best_path(library, np.full((2, 20), np.inf), [0, 1], 60.0).tolist() == [-1, -1]


def test_viterbi_on_a_noisy_clip_and_clips_stay_apart():
    motion = synthetic_motion()
    library, frames = make_library(motion), noisy_clip(motion)
    alone, jointly = (DEFAULT.model_copy(update={"smoothing": s}) for s in ("none", "viterbi"))
    single = [r.library_index for r in match_clip(library, frames, 60.0, alone)]
    joint = [r.library_index for r in match_clip(library, frames, 60.0, jointly)]
    # 12 px noise: frame by frame the choice wanders (measured [10, 11, 14, 16, 19]); the path keeps the order
    # and every frame within one row.
    assert np.all(np.diff(joint) >= 0) and max(abs(j - k) for j, k in zip(joint, range(10, 20, 2))) <= 1
    assert joint != single or max(abs(j - k) for j, k in zip(single, range(10, 20, 2))) <= 1
    # The same clicks 4 clip frames apart claim a performer twice as fast as the teaching one: outside the
    # default's speed tolerance, the path lags (measured [11, 12, 14, 15, 16]) unless the tolerance is raised.
    fast = [Clicks(c.joint_names, c.xy, IMAGE_WH, frame=4 * i) for i, c in enumerate(frames)]
    loose = DEFAULT.model_copy(update={"smoothing": "viterbi", "viterbi": ViterbiConfig(speed_tolerance=1.0)})
    lagging = [r.library_index for r in match_clip(library, fast, 60.0, jointly)]
    followed = [r.library_index for r in match_clip(library, fast, 60.0, loose)]
    assert lagging[-1] < 17 and max(abs(j - k) for j, k in zip(followed, range(10, 20, 2))) <= 1
    alone = match_clip(library, frames[:1], 60.0, DEFAULT.model_copy(update={"smoothing": "viterbi"}), clip="b")
    assert alone[0].library_index == single[0] and alone[0].clip == "b"


@pytest.fixture(scope="module")
def scene_library():
    lib, scenarios = held_out_scene(0)
    return Library.from_motions([m for m, _ in lib], [f for _, f in lib]), scenarios["other_body"]


def test_index_proposes_the_true_frame(scene_library):
    library, motions = scene_library
    index = CoarseIndex.build(library, 64)
    rng = np.random.default_rng(21)
    found = []
    for _ in range(30):
        m = int(rng.integers(3))
        k = int(rng.integers(0, (motions[m].n_frames - 1) // 2)) * 2 + 1
        q = make_query(rng, motions[m], k, 5.0, swap_rate=0.0)
        cand = index.candidates(readings(Clicks(q.names, q.xy, q.image_wh), DEFAULT), 32)
        near = np.flatnonzero((library.motion_index == m) & (np.abs(library.frame_index - k) <= 1))
        found.append(np.isin(near, cand).any())
    # Another body, random cameras, 5 px, 0-2 missing clicks: measured 30/30 with 32 candidates of 225.
    assert np.mean(found) >= 0.9


def test_index_match_equals_the_full_match_when_the_truth_is_proposed():
    motion = synthetic_motion()
    library = make_library(motion)
    _, clicks = broadcast_view(motion[30], seed=2)
    index = CoarseIndex.build(library, 64)
    on = DEFAULT.model_copy(update={"index": IndexConfig(mode="on", candidates=8)})
    via = match_clicks(library, clicks, on, index)
    full = match_clicks(library, clicks, DEFAULT)
    assert via.library_index == full.library_index == 30 and via.score == pytest.approx(full.score, abs=1e-9)
    assert "not proposed by the shortlist" in via.frame_reasons


def test_cache_is_reused_rebuilt_when_stale_broken_or_tampered_and_bit_identical(tmp_path, monkeypatch):
    library = make_library(synthetic_motion())
    first = load_or_build(library, 16, tmp_path)
    path = cache_path(first.key, tmp_path)
    assert [p.name for p in tmp_path.iterdir()] == [path.name]      # one file, named by the content hash
    data = path.read_bytes()
    save_index(CoarseIndex.build(library, 16), tmp_path / "again.npz")
    assert (tmp_path / "again.npz").read_bytes() == data            # deterministic, fixed zip times
    (tmp_path / "again.npz").unlink()

    def no_build(*args, **kwargs):
        raise AssertionError("rebuilt although the cache is current")

    monkeypatch.setattr(CoarseIndex, "build", classmethod(no_build))
    reused = load_or_build(library, 16, tmp_path)
    assert np.array_equal(reused.features, first.features) and reused.key == first.key
    monkeypatch.undo()
    other = make_library(synthetic_motion()[::-1].copy())
    stale = load_or_build(other, 16, tmp_path)                      # different content: its own file
    assert stale.key != first.key and cache_path(stale.key, tmp_path).is_file() and path.read_bytes() == data
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["features"][3, 2] += 0.5                                 # edited, key and checksum kept
    with path.open("wb") as fh:
        np.savez(fh, **arrays)
    assert load_index(path, first.key) is None                      # same key, other features: detected
    assert np.array_equal(load_or_build(library, 16, tmp_path).features, first.features)  # and rebuilt
    path.write_bytes(b"not a zip")
    assert load_or_build(library, 16, tmp_path).key == first.key    # broken: rebuilt
    assert path.read_bytes() == data


def test_index_cache_lives_in_the_cache_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir() == tmp_path / "xdg" / "mitori" / "index"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert cache_dir() == Path.home() / ".cache" / "mitori" / "index"

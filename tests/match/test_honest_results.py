"""What a result says about how it was found: the index's use and rows scored, ambiguity >= 1 under viterbi, clip
candidates shared by every frame, and a read-only ``mitori match`` writing nothing beside the set."""

from __future__ import annotations

import numpy as np
import pytest
from test_matcher import IMAGE_WH, broadcast_view, make_library, noisy_clip, synthetic_motion

from match.clip import clip_candidates, match_clip, shifted_rows
from match.config import DEFAULT, IndexConfig
from match.index import CoarseIndex
from match.matcher import match_clicks, proposals
from match.result import Clicks
from match.shortlist import Shortlist

VITERBI = DEFAULT.model_copy(update={"smoothing": "viterbi"})


@pytest.fixture(scope="module")
def clip_scene():
    motion = synthetic_motion()
    return make_library(motion), noisy_clip(motion)


def test_ambiguity_is_at_least_one_under_viterbi(clip_scene):
    library, frames = clip_scene
    results = match_clip(library, frames, 60.0, VITERBI)
    # 12 px noise: the path's choice is not each frame's own argmin (that made ambiguity < 1 before); now both
    # compare whole paths: the best avoiding the choice at that frame over the best.
    assert all(r.smoothing == "viterbi" for r in results)
    assert all(r.ambiguity >= 1 and r.runner_up.ratio >= 1 for r in results)
    assert min(r.ambiguity for r in results) < 1.5            # measured 1.0x-1.2: a noisy clip is ambiguous


def test_result_records_the_index_and_the_rows_scored():
    motion = synthetic_motion()
    library = make_library(motion)
    _, clicks = broadcast_view(motion[30], seed=2)
    full = match_clicks(library, clicks, DEFAULT)
    assert (full.index_used, full.rows_scored) == (False, len(library))
    on = DEFAULT.model_copy(update={"index": IndexConfig(mode="on", candidates=4)})
    via = match_clicks(library, clicks, on, Shortlist.build(library))
    assert via.index_used and 4 <= via.rows_scored < len(library) / 2
    assert via.library_index == full.library_index
    entry = via.to_entry()
    assert entry["index_used"] is True and entry["rows_scored"] == via.rows_scored


def test_clip_candidates_cover_every_frame_of_the_clip(clip_scene):
    library, frames = clip_scene
    index = Shortlist.build(library)
    conf = VITERBI.model_copy(update={"index": IndexConfig(mode="on", candidates=3)})
    shared = clip_candidates(library, frames, 60.0, conf, index)
    own = [proposals(index, c, conf) for c in frames]
    # rows step by 2 teaching frames at 30 fps: 8 clip frames at 60 fps = 4 teaching frames = 2 rows
    for u in range(len(frames)):
        for t in range(len(frames)):
            moved = shifted_rows(library, own[t], np.full(len(own[t]), (frames[u].frame - frames[t].frame) / 2.0))
            assert np.isin(moved, shared[u]).all()
    results = match_clip(library, frames, 60.0, conf, index)
    assert all(r.index_used and r.ambiguity >= 1 for r in results)
    assert np.all(np.diff([r.library_index for r in results]) >= 0)


def test_shifted_rows_moves_within_a_motion():
    motion = synthetic_motion(10)
    library = make_library(motion, motion)                    # frame_index 2 f + 5, rows 0-9 and 10-19
    rows = shifted_rows(library, np.array([2, 12, 9]), np.array([4.0, -100.0, 50.0]))
    assert rows.tolist() == [4, 10, 9]


def test_read_only_match_writes_nothing_beside_the_set_and_a_limb_only_motion_matches(tmp_path, monkeypatch):
    from base.joints import COCO17, LIMB_JOINTS
    from match.annotations import AnnotatedFrame, Annotations, save_annotations
    from mitori.cli import main
    from teaching.teaching_set import TeachingSet
    from triangulate.motion import Motion3D

    motion = synthetic_motion(40)
    data = tmp_path / "data"
    data.mkdir()
    with TeachingSet(data / "set.h5", "w") as ts:
        # only the 12 limb joints: no face, no pelvis or neck
        ts.add_motion(Motion3D(motion[:, [COCO17.index(j) for j in LIMB_JOINTS]], LIMB_JOINTS, 30.0, "toy"))
    _, clicks = broadcast_view(motion[20], seed=2)
    save_annotations(Annotations(IMAGE_WH, 60.0, (AnnotatedFrame(clicks),)), data / "clicks.json")
    before = {p.name: p.stat().st_mtime_ns for p in data.iterdir()}
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    out = tmp_path / "out" / "r.json"
    (data / "set.h5").chmod(0o444)
    assert main(["match", str(data / "set.h5"), str(data / "clicks.json"), "-o", str(out),
                 "--set", "match.index.mode=on", "--set", "match.index.kind=similarity"]) == 0
    assert {p.name: p.stat().st_mtime_ns for p in data.iterdir()} == before
    assert len(list((tmp_path / "xdg" / "mitori" / "index").glob("*.npz"))) == 1
    import json

    entry = json.loads(out.read_text())["frames"][0]
    assert (entry["motion"], entry["teaching_frame"], entry["index_used"]) == ("toy", 20, True)
    assert set(entry["joints3d"]) == set(LIMB_JOINTS)


def test_frames_sharing_a_clip_id_are_matched_jointly_by_default(clip_scene):
    library, frames = clip_scene
    assert DEFAULT.smoothing == "auto"
    jointly = match_clip(library, frames, 60.0, DEFAULT, clip="c1")
    alone = match_clip(library, frames, 60.0, DEFAULT)                   # no clip id: each frame on its own
    assert {r.smoothing for r in jointly} == {"viterbi"} and {r.smoothing for r in alone} == {"3tap"}
    assert [r.library_index for r in jointly] == [r.library_index for r in match_clip(library, frames, 60.0, VITERBI)]


def test_an_annotation_file_without_fps_warns_when_a_clip_is_matched_jointly(clip_scene, tmp_path, caplog):
    from match.annotations import AnnotatedFrame, Annotations, load_annotations, save_annotations
    from match.run import match_annotations

    library, frames = clip_scene
    path = tmp_path / "clicks.json"
    save_annotations(Annotations(IMAGE_WH, None, tuple(AnnotatedFrame(c, "c1") for c in frames)), path)
    notes = load_annotations(path)
    assert notes.fps is None and "fps" not in path.read_text()
    with caplog.at_level("WARNING"):
        results = match_annotations(DEFAULT, tmp_path / "unused.h5", path, library)
    assert "gives no fps" in caplog.text and "'c1'" in caplog.text
    # without fps the clip frames advance one teaching frame per clip frame; here 8 clip frames = 8 teaching
    # frames = 4 rows per step, not the 2 rows of the clicked frames: the path still orders them
    assert np.all(np.diff([r.library_index for r in results]) >= 0)


def test_the_camera_is_perspective_when_the_focal_length_is_given_or_the_body_is_large():
    from match.viewpoint import resolve_camera

    fit = DEFAULT.fit
    assert fit.camera == "auto"
    small = np.array([[100.0, 100.0], [150.0, 300.0]])
    assert resolve_camera(fit, small, (1920, 1080)).camera == "weak"
    near = resolve_camera(fit, np.array([[100.0, 100.0], [150.0, 700.0]]), (1920, 1080))   # 600 of 1080 px tall
    assert (near.camera, near.focal_prior_px) == ("perspective", 1920.0)
    given = resolve_camera(fit, small, (1920, 1080), 2500.0)
    assert (given.camera, given.focal_prior_px, given.sigma_log_focal) == ("perspective", 2500.0, 0.05)
    motion = synthetic_motion()
    _, clicks = broadcast_view(motion[30], seed=2)
    with_focal = Clicks(clicks.joint_names, clicks.xy, clicks.image_wh, frame=clicks.frame, focal_px=3000.0)
    r = match_clicks(make_library(motion), with_focal, DEFAULT)
    assert r.camera.model == "perspective" and r.to_entry()["camera"]["focal_px"] == pytest.approx(3000, rel=0.2)


def test_rerank_absorbs_another_performers_forearms():
    from base.joints import COCO17

    motion = synthetic_motion()
    library = make_library(motion)
    longer = motion[30].copy()
    for side in ("left", "right"):
        e, w = COCO17.index(f"{side}_elbow"), COCO17.index(f"{side}_wrist")
        longer[w] = longer[e] + 1.15 * (longer[w] - longer[e])         # forearms 15 % longer
    _, clicks = broadcast_view(longer, seed=2)
    plain = match_clicks(library, clicks, DEFAULT)
    again = match_clicks(library, clicks, DEFAULT.model_copy(update={"rerank": 4}))
    assert plain.segment_scales is None and again.library_index == 30
    # noise-free clicks: measured forearm 1.115 (the prior about 1 holds it back), the rest 0.98-0.99; score 15.8 -> 3.1
    assert again.segment_scales["forearm"] == pytest.approx(1.15, abs=0.04)
    assert all(abs(v - 1) < 0.05 for k, v in again.segment_scales.items() if k != "forearm")
    assert again.score < plain.score / 2 and again.ambiguity >= 1


def test_figures_name_the_motions_explain_gaps_and_write_the_flags(tmp_path):
    from base.joints import mirror_name
    from match.annotations import AnnotatedFrame, Annotations
    from match.figures import flags_text, save_figures, unscored_note

    motion = synthetic_motion()
    library = make_library(motion, motion[::-1].copy())
    _, clicks = broadcast_view(motion[30], seed=2)
    swapped = Clicks(tuple(mirror_name(n) for n in clicks.joint_names), clicks.xy, IMAGE_WH, frame=7)
    conf = DEFAULT.model_copy(update={"index": IndexConfig(mode="on", candidates=4)})
    r = match_clicks(library, swapped, conf, CoarseIndex.build(library, 32))
    assert r.swapped and "SWAPPED" in flags_text(r) and "start won" in flags_text(r)
    assert "not proposed by the shortlist" in unscored_note(r)
    written = save_figures([r], library, Annotations(IMAGE_WH, 60.0, (AnnotatedFrame(swapped),)), tmp_path)
    assert sorted(p.name for p in written) == [f"clip_frame000007_{k}.png" for k in ("clicks", "pose", "scores")]
    assert all(p.stat().st_size > 10_000 for p in written)

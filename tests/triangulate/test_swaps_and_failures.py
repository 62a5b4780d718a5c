"""Left/right swaps in one camera are undone; input that cannot be triangulated fails with the reason (issue 16,
defect 9); large dropped shares are said on the console."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from cli import mitori, one_clean_error_line

from base.errors import InputError
from base.joints import mirror_name
from capture.cameras.group import CameraGroup
from capture.keypoints.tracks2d import Tracks2D, save_tracks_npz
from mitori.synthetic import batting_swing, body_proportions, observe, ring_rig
from triangulate import triangulate_tracks
from triangulate.config import TriangulateConfig
from triangulate.motion import Motion3D
from triangulate.swaps import fix_swaps


@pytest.fixture(scope="module")
def scene():
    rig = ring_rig(4, seed=2)
    full = batting_swing(body_proportions(1.8), seed=3)
    motion = Motion3D(full.xyz[:60], full.joint_names, full.fps, "swing")
    return rig, motion, observe(rig, motion, noise_px=1.0, seed=4)


def _mirrored(tracks: Tracks2D, camera: int, frames) -> Tracks2D:
    names = list(tracks.joint_names)
    perm = [names.index(mirror_name(n)) for n in names]
    xy, score = tracks.xy.copy(), tracks.score.copy()
    xy[camera, frames] = tracks.xy[camera, frames][:, perm]
    score[camera, frames] = tracks.score[camera, frames][:, perm]
    return Tracks2D(xy, score, tracks.joint_names, tracks.camera_names, tracks.fps)


def test_swaps_in_one_camera_are_undone(scene, caplog):
    rig, motion, tracks = scene
    bad = _mirrored(tracks, 1, slice(20, 45))
    xy, score, swapped = fix_swaps(rig, bad.xy, bad.score, bad.joint_names)
    assert np.flatnonzero(swapped[1]).tolist() == list(range(20, 45))
    assert not swapped[[0, 2, 3]].any()
    np.testing.assert_array_equal(xy, tracks.xy)
    with caplog.at_level(logging.WARNING, logger="triangulate"):
        fixed, quality = triangulate_tracks(rig, bad, conf=TriangulateConfig(smooth=False))
    assert quality["summary"]["swapped_frames"][rig.names[1]] == 25
    assert any("swapped in 25 of 60 frames (20-44)" in r.getMessage() for r in caplog.records)
    plain, _ = triangulate_tracks(rig, bad, conf=TriangulateConfig(smooth=False, fix_swaps=False))
    err = [np.nanmean(np.linalg.norm(m.xyz[20:45] - motion.xyz[20:45], axis=-1)) for m in (fixed, plain)]
    assert err[0] < 0.004 and err[0] < err[1]  # measured 3.2 mm swapped back vs 5.4 mm with the gate alone


def test_clean_tracks_are_left_alone(scene):
    rig, _, tracks = scene
    _, _, swapped = fix_swaps(rig, tracks.xy, tracks.score, tracks.joint_names)
    assert not swapped.any()
    _, _, swapped = fix_swaps(rig.subset([0, 1]), tracks.xy[:2], tracks.score[:2], tracks.joint_names)
    assert not swapped.any()                          # two cameras cannot say which one swapped


def _tracks(tracks: Tracks2D, xy=None, score=None, cameras=None) -> Tracks2D:
    idx = list(range(len(tracks.camera_names))) if cameras is None else cameras
    xy = tracks.xy[idx] if xy is None else xy
    score = tracks.score[idx] if score is None else score
    return Tracks2D(xy, score, tracks.joint_names, tuple(tracks.camera_names[i] for i in idx), tracks.fps)


def _one_pose(rig: CameraGroup) -> CameraGroup:
    return CameraGroup(rig.names, rig.K, rig.dist, np.repeat(rig.cam_from_world[:1], len(rig), 0), rig.image_wh)


@pytest.mark.parametrize("case, needle", [
    ("no frames", "0 frames"), ("one camera", "at least 2 cameras"), ("all NaN", r"all missing \(NaN\)"),
    ("zero score", "all of zero score"), ("one pose", "all sit at one position")])
def test_nothing_reconstructible_fails_with_the_reason(scene, case, needle):
    rig, _, tracks = scene
    c, f, j = tracks.score.shape
    cams = rig
    if case == "no frames":
        bad = _tracks(tracks, np.zeros((c, 0, j, 2)), np.zeros((c, 0, j)))
    elif case == "one camera":
        bad = _tracks(tracks, cameras=[0])
    elif case == "all NaN":
        bad = _tracks(tracks, np.full_like(tracks.xy, np.nan), np.zeros_like(tracks.score))
    elif case == "zero score":
        bad = _tracks(tracks, score=np.zeros_like(tracks.score))
    else:
        cams = _one_pose(rig)
    with pytest.raises(InputError, match=needle):
        triangulate_tracks(cams, bad if case != "one pose" else tracks)


def test_cli_exits_1_with_one_line(scene, tmp_path):
    rig, _, tracks = scene
    rig.save(tmp_path / "calib.toml")
    save_tracks_npz(_tracks(tracks, score=np.zeros_like(tracks.score)), tmp_path / "zero.npz")
    out = tmp_path / "m.npz"
    proc = mitori("triangulate", "--calibration", tmp_path / "calib.toml", "--keypoints", tmp_path / "zero.npz",
                  "-o", out)
    one_clean_error_line(proc, 1, "zero score", "zero.npz", "calib.toml")
    assert not out.exists() and not out.with_suffix(".json").exists()
    _one_pose(rig).save(tmp_path / "same.toml")
    save_tracks_npz(tracks, tmp_path / "tracks.npz")
    proc = mitori("triangulate", "--calibration", tmp_path / "same.toml", "--keypoints", tmp_path / "tracks.npz",
                  "-o", out)
    one_clean_error_line(proc, 1, "one position")


def test_large_dropped_share_is_said(scene, caplog):
    rig, _, tracks = scene
    xy = tracks.xy.copy()
    xy[2, :, :] += 80.0                                  # camera 2 is off by 80 px everywhere
    with caplog.at_level(logging.WARNING, logger="triangulate"):
        triangulate_tracks(rig, _tracks(tracks, xy), conf=TriangulateConfig(gate="fixed"))
    msg = [r.getMessage() for r in caplog.records if "robust gate dropped" in r.getMessage()]
    assert msg and "warning above 10%" in msg[0] and f"{rig.names[2]} 100%" in msg[0]


def test_auto_smoothing_follows_the_data(scene, rng):
    rig, motion, tracks = scene
    from triangulate.reconstruct import wants_smoothing

    conf = TriangulateConfig()
    assert conf.smooth == "auto"
    on, why = wants_smoothing(motion.xyz, conf, 1.0)
    assert on and "below 50%" in why
    shuffled = motion.xyz[rng.permutation(motion.n_frames)]       # unrelated poses, not a motion
    assert not wants_smoothing(shuffled, conf, 1.0)[0]
    assert not wants_smoothing(motion.xyz[:5], conf, 1.0)[0]      # too short to say
    assert not wants_smoothing(motion.xyz, conf, 1e-9)[0]         # noise-free: nothing to smooth
    assert wants_smoothing(shuffled, TriangulateConfig(smooth=True), 1.0)[0]
    _, quality = triangulate_tracks(rig, tracks)
    assert quality["summary"]["smoothed"] is True


def test_the_second_round_triangulates_only_the_changed_frames(scene, monkeypatch):
    """Swaps in two cameras (the second round runs): both swapped back, the second round triangulating again
    only the frames a fix changed (a frame no fix touched has the first round's inputs and projections)."""
    import triangulate.points as points

    rig, _, tracks = scene
    bad = _mirrored(_mirrored(tracks, 1, slice(20, 45)), 0, slice(50, 58))
    frames = []
    real = points.triangulate
    monkeypatch.setattr(points, "triangulate", lambda cams, xy, *a: frames.append(xy.shape[1]) or real(cams, xy, *a))
    xy, score, swapped = fix_swaps(rig, bad.xy, bad.score, bad.joint_names)
    np.testing.assert_array_equal(xy, tracks.xy)
    np.testing.assert_array_equal(score, tracks.score)
    assert swapped[1, 20:45].all() and swapped[0, 50:58].all() and swapped.sum() == 33
    assert frames[:4] == [60] * 4 and sum(frames[4:]) <= 3 * 33   # round 2: only the fixed frames' views


def _face_mirrored(tracks: Tracks2D, camera: int, frames) -> Tracks2D:
    names = list(tracks.joint_names)
    perm = [names.index(mirror_name(n)) if any(p in n for p in ("eye", "ear")) else j for j, n in enumerate(names)]
    xy, score = tracks.xy.copy(), tracks.score.copy()
    xy[camera, frames] = tracks.xy[camera, frames][:, perm]
    score[camera, frames] = tracks.score[camera, frames][:, perm]
    return Tracks2D(xy, score, tracks.joint_names, tracks.camera_names, tracks.fps)


@pytest.mark.parametrize("camera", [0, 1, 2, 3])
def test_a_swap_facing_another_camera_is_undone_face_included(scene, camera):
    """On a ring of four each camera faces another: only that pair tells the left eye from the right, so the
    face triangulated for one follows the other's. A whole-person swap in any camera is undone, face included
    (before, one facing a camera checked earlier left both faces mirrored)."""
    rig, _, tracks = scene
    bad = _mirrored(tracks, camera, slice(5, 15))
    xy, _, swapped = fix_swaps(rig, bad.xy, bad.score, bad.joint_names)
    np.testing.assert_array_equal(xy, tracks.xy)
    assert np.flatnonzero(swapped.any(0)).tolist() == list(range(5, 15)) and swapped[camera, 5:15].all()


def test_a_face_mirrored_alone_is_never_made_worse(scene):
    """A face mirrored alone in one camera of a facing pair: swapped back where one camera's doubt is at least
    twice as clear as the other's, else left; never a correct face mirrored (measured: 80, 72, 80 and 52 of 80
    wrong observations left in cameras 0-3, so some are undone)."""
    rig, _, tracks = scene
    total_before = total_after = 0
    for camera in range(4):
        bad = _face_mirrored(tracks, camera, slice(10, 30))
        xy, _, _ = fix_swaps(rig, bad.xy, bad.score, bad.joint_names)
        wrong_before = (bad.xy != tracks.xy).any(-1).sum()
        wrong_after = (xy != tracks.xy).any(-1).sum()
        assert wrong_after <= wrong_before, (camera, wrong_before, wrong_after)
        assert not (xy != tracks.xy).any(-1)[np.arange(4) != camera].any()     # no other camera touched
        total_before, total_after = total_before + wrong_before, total_after + wrong_after
    assert total_after <= total_before - 20, (total_before, total_after)     # measured 284 of 320: not a no-op

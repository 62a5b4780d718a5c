"""Several people per frame: the person consistent across cameras is chosen, not the first or most confident."""

from __future__ import annotations

import json

import numpy as np

from capture.keypoints import COCO_17, read_tracks
from mitori.synthetic import batting_swing, body_proportions, ring_rig
from triangulate.people import choose_people


def _scene(rng, n_cameras=4):
    rig = ring_rig(n_cameras, seed=3)
    athlete = batting_swing(body_proportions(1.75), seed=0, duration_s=0.5)
    bystander = athlete.xyz[::-1] + np.array([1.2, 0.8, 0.0])         # another body, elsewhere
    return rig, athlete, rig.project(athlete.xyz), rig.project(bystander)


def test_consistent_person_wins_over_confidence_and_order(rng):
    rig, athlete, a, b = _scene(rng)
    c, f, j, _ = a.shape
    xy = np.stack([b, a], axis=2)                                      # the bystander comes first
    score = np.ones((c, f, 2, j))
    score[:, :, 0] *= 0.5
    score[:, :, 1] *= 0.9                                             # overall the athlete is surer ...
    score[0, :, 0] = 0.95                                             # ... but not in camera 0
    ghost = xy[1, :, 0] + rng.normal(0, 300, xy[1, :, 0].shape)       # and camera 1 has a confident 2D ghost
    xy[1, :, 0] = ghost
    score[1, :, 0] = 1.0
    swap = rng.random((c, f)) < 0.3                                   # in some frames the order flips
    xy[swap] = xy[swap][:, ::-1]
    score[swap] = score[swap][:, ::-1]
    chosen = choose_people(xy, score, rig)
    truth = np.where(swap, 0, 1)
    assert (chosen == truth).all()
    # without calibration the most confident person is kept, whoever it is
    assert (choose_people(xy, score, None)[0] == np.where(swap[0], 1, 0)).all()


def test_read_tracks_openpose_several_people(tmp_path, rng):
    rig, athlete, a, b = _scene(rng, 3)
    for cam in range(3):
        folder = tmp_path / f"cam{cam}"
        folder.mkdir()
        for frame in range(a.shape[1]):
            people = []
            for pts, conf in ((b, 0.5), (a, 0.9)) if (frame + cam) % 2 else ((a, 0.9), (b, 0.5)):
                rows = np.column_stack([pts[cam, frame], np.full(17, conf)])
                people.append({"pose_keypoints_2d": rows.ravel().tolist()})
            (folder / f"v_{frame}_keypoints.json").write_text(json.dumps({"people": people}))
    tracks = read_tracks([tmp_path / f"cam{k}" for k in range(3)], layout=COCO_17, cameras=rig, fps=60.0)
    assert tracks.camera_names == rig.names[:3]
    np.testing.assert_allclose(tracks.xy, a, atol=1e-9)


def test_a_miscalibrated_camera_keeps_its_only_person(rng):
    """The Pose2Sim demo's case: camera 0 sees a bystander, camera 3 (off by 86 px, like a drifted
    calibration) sees only the athlete. Choosing camera 3's absent (NaN-padded) slot made the other three
    cameras "consistent" and dropped camera 3's detections in all 30 frames; an absent person never anchors a
    choice now."""
    rig, athlete, a, b = _scene(rng)
    c, f, j, _ = a.shape
    a = a.copy()
    a[3] += np.array([80.0, -32.0])                                  # median 4-camera error 23 px > 15
    xy = np.full((c, f, 2, j, 2), np.nan)
    xy[:, :, 0] = a
    xy[0, :, 1] = b[0]
    score = np.where(np.isfinite(xy).all(-1), 0.8, 0.0)
    chosen = choose_people(xy, score, rig)
    assert (chosen == 0).all()

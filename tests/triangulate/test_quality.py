"""Quality numbers: the smoothed clip's uncertainty from the refinement's own information (exact against a dense
inverse, and calibrated against the actual error), and the per-camera error mean over the cameras used."""

from __future__ import annotations

import numpy as np
import pytest

from base.joints import COCO17
from mitori.synthetic import body_proportions, observe, ring_rig
from mitori.synthetic.broadcast import jumping_jack
from triangulate import Motion3D, triangulate_tracks
from triangulate.config import TriangulateConfig
from triangulate.formats import used_camera_mean
from triangulate.quality import banded_inverse_trace_mm


def _dense(ab: np.ndarray) -> np.ndarray:
    u, n = ab.shape[0] - 1, ab.shape[1]
    A = np.zeros((n, n))
    for d in range(u + 1):
        idx = np.arange(n - d)
        A[idx, idx + d] = A[idx + d, idx] = ab[u - d, d:]
    return A


def test_banded_inverse_matches_the_dense_inverse(rng):
    joints, frames, u = 3, 7, 6
    m = frames * 3
    A = np.zeros((joints * m, joints * m))
    for j in range(joints):                                   # block-diagonal per joint, as the refinement's is
        B = rng.normal(0, 0.3, (m, m)) * (np.abs(np.subtract.outer(np.arange(m), np.arange(m))) <= u)
        A[j * m:(j + 1) * m, j * m:(j + 1) * m] = (B + B.T) / 2 + 5.0 * np.eye(m)     # diagonally dominant: SPD
    n = joints * m
    ab = np.zeros((u + 1, n))
    for d in range(u + 1):                                    # upper banded storage: ab[u + i - j, j] = A[i, j]
        ab[u - d, d:] = A[np.arange(n - d), np.arange(d, n)]
    want = 1000 * np.sqrt(np.diag(np.linalg.inv(A)).reshape(joints, frames, 3).sum(-1)).T
    np.testing.assert_allclose(banded_inverse_trace_mm(ab, joints), want, rtol=1e-10)


def test_smoothed_uncertainty_is_updated_and_calibrated():
    rig = ring_rig(4, seed=3)
    pose = jumping_jack(body_proportions(1.75), duration_s=0.1).xyz[0]
    t = np.arange(60)[:, None, None] / 60.0
    truth = Motion3D(pose + t * np.array([0.8, 0.3, 0.0]), COCO17, 60.0, "glide")  # no acceleration: no bias
    errors, predicted, plain = [], [], []
    for seed in range(6):
        tracks = observe(rig, truth, noise_px=1.0, seed=seed)
        smooth, q = triangulate_tracks(rig, tracks, conf=TriangulateConfig(smooth=True, pixel_noise_px=1.0))
        _, q0 = triangulate_tracks(rig, tracks, conf=TriangulateConfig(smooth=False, pixel_noise_px=1.0))
        errors.append(np.linalg.norm(smooth.xyz - truth.xyz, axis=-1) * 1000)
        predicted.append(q["uncertainty_mm"])
        plain.append(q0["uncertainty_mm"])
    rms = lambda a: float(np.sqrt(np.nanmean(np.square(a))))  # noqa: E731
    # measured: actual RMS error 1.73 mm, predicted 2.31 mm (the posterior under the smoothness prior is a little
    # conservative, as the DLT's own is: 4.17 predicted for 3.57 actual); before, smoothing reported the DLT's 4.17
    assert rms(errors) < rms(predicted) < 1.6 * rms(errors), (rms(errors), rms(predicted))
    assert rms(predicted) < 0.7 * rms(plain)


def test_per_camera_errors_are_averaged_over_the_cameras_used():
    err = np.array([[[1.0, 2.0]], [[3.0, np.nan]], [[50.0, 60.0]]])   # (C=3, F=1, J=2); camera 3 was dropped
    masked = np.where([[[True, True]], [[True, False]], [[False, False]]], err, np.nan)
    np.testing.assert_allclose(used_camera_mean(masked), [[2.0, 2.0]])           # files from now on
    np.testing.assert_allclose(used_camera_mean(err, np.array([[2.0, 1.0]])), [[2.0, 2.0]])  # older files
    assert np.isnan(used_camera_mean(np.full((2, 1, 1), np.nan))).all()


def test_a_triangulated_sets_mean_agrees_with_the_report(tmp_path):
    import json

    from capture.keypoints.tracks2d import save_tracks_npz
    from teaching import ops
    from triangulate.run import main

    rig = ring_rig(4, seed=5)
    truth = jumping_jack(body_proportions(1.75), duration_s=0.5)
    rig.save(tmp_path / "rig.toml")
    save_tracks_npz(observe(rig, truth, noise_px=1.0, outlier_rate=0.1, seed=4), tmp_path / "tracks.npz")
    main(TriangulateConfig(), tmp_path / "rig.toml", tmp_path / "tracks.npz", tmp_path / "m.npz")
    report = json.loads((tmp_path / "m.json").read_text())
    assert report["observations_dropped_fraction"] > 0.05                  # the gate dropped the outliers
    ops.add(tmp_path / "set.h5", tmp_path / "m.npz")
    mean = ops.info(tmp_path / "set.h5")[0]["quality"]["reproj_error_px"]
    assert mean == pytest.approx(report["mean_reproj_error_px"], abs=1e-4)  # the report rounds to 4 decimals


def test_a_camera_that_reprojects_far_worse_is_named():
    """drifted_cameras: a camera at 2x the others' median error and 3 px above it is named with the numbers
    and what to try; similar cameras, near noise-free ones, two cameras, or no observations, are not."""
    from triangulate.quality import camera_medians, drifted_cameras

    rng = np.random.default_rng(5)
    err = rng.rayleigh(1.0, (4, 50, 12)) * np.array([8.0, 7.0, 17.0, 6.0])[:, None, None] / 1.1774  # medians
    used = np.ones(err.shape, dtype=bool)
    used[0, :, :3] = False
    np.testing.assert_allclose(camera_medians(err, used), [8.0, 7.0, 17.0, 6.0], rtol=0.1)
    lines = drifted_cameras(camera_medians(err, used), ["cam01", "cam02", "cam03", "cam04"])
    assert len(lines) == 1 and lines[0].startswith("camera cam03 reprojects 2.6x worse")
    assert "[refine] enabled = true" in lines[0] and "mitori calibrate refine" in lines[0]
    assert drifted_cameras(camera_medians(err[[0, 1, 3]], used[[0, 1, 3]]), ["a", "b", "d"]) == []       # alike
    assert drifted_cameras(camera_medians(err * 0.1, used), list("abcd")) == []   # 1.7 px against 0.7: noise-free
    assert drifted_cameras(camera_medians(err[[0, 2]], used[[0, 2]]), ["a", "c"]) == []             # two cameras
    exact = np.zeros(err.shape)
    exact[1] = 5.0                                                       # the others reproject exactly
    assert drifted_cameras(camera_medians(exact, used), list("abcd")) == [
        "camera b reprojects far worse than the others (median 5.0 px against 0.0 px): its calibration may have "
        "moved since it was made (a bumped tripod), or its detector is poorer; a rig refined from the subject often "
        "helps: [refine] enabled = true in the run config, or mitori calibrate refine"]
    used[2] = False
    assert drifted_cameras(camera_medians(err, used), ["a", "b", "c", "d"]) == []


def test_triangulate_tracks_names_a_knocked_camera(caplog):
    """A camera knocked by 3 deg / 5 cm after calibration reprojects several times worse than the others: the
    run names it, with the numbers (and here also the camera facing it, whose rays the shifted points follow:
    measured 13.8 and 12.4 px against 2.1 and 2.8); the untouched rig says nothing. The medians are in the
    summary."""
    from triangulate.selfcal import knocked_rig

    rig = ring_rig(4, seed=3)
    truth = jumping_jack(body_proportions(1.75), duration_s=0.5)
    tracks = observe(rig, truth, noise_px=1.0, seed=1)
    conf = TriangulateConfig(smooth=False)
    with caplog.at_level("WARNING"):
        _, q = triangulate_tracks(rig, tracks, conf=conf)
    assert "reprojects" not in caplog.text
    assert max(q["summary"]["median_reproj_error_px_per_camera"].values()) < 2.0     # measured ~0.9 px
    caplog.clear()
    with caplog.at_level("WARNING"):
        _, q = triangulate_tracks(knocked_rig(rig, (2,), 3.0, 0.05, seed=0), tracks, conf=conf)
    medians = q["summary"]["median_reproj_error_px_per_camera"]
    name = rig.names[2]
    assert f"camera {name} reprojects" in caplog.text, (caplog.text, medians)
    assert medians[name] == max(medians.values()), medians

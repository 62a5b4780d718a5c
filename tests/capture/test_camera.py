"""CameraGroup: construction checks, projection against hand computation and OpenCV, undistortion."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from rigs import make_rig

from base.errors import ShapeError
from capture.cameras.group import CameraGroup


def _one_camera(dist=(0, 0, 0, 0, 0), fisheye=False):
    K = [[1000.0, 0, 640.0], [0, 1000.0, 360.0], [0, 0, 1]]
    pose = np.hstack([np.eye(3), [[0.1], [-0.2], [0.0]]])
    return CameraGroup(("a",), [K], [dist], [pose], [[1280, 720]], fisheye)


def test_project_pinhole_matches_hand_computation():
    cam = _one_camera()
    # X = (0.4, 0.2, 2.0) -> camera (0.5, 0.0, 2.0) -> u = 1000 * 0.25 + 640, v = 0 + 360
    uv = cam.project(np.array([0.4, 0.2, 2.0]))
    np.testing.assert_allclose(uv, [[890.0, 360.0]], atol=1e-12)


@pytest.mark.parametrize("fisheye", [False, True])
def test_project_matches_opencv_with_distortion(fisheye, rng):
    rig = make_rig(3, seed=1, fisheye=fisheye)
    pts = rng.uniform([-1, -1, 0], [1, 1, 2], (200, 3))
    ours = rig.project(pts)
    for c in range(len(rig)):
        rvec, _ = cv2.Rodrigues(rig.R[c])
        if fisheye:
            ref, _ = cv2.fisheye.projectPoints(pts[:, None, :], rvec, rig.t[c], rig.K[c], rig.dist[c])
        else:
            ref, _ = cv2.projectPoints(pts, rvec, rig.t[c], rig.K[c], rig.dist[c])
        np.testing.assert_allclose(ours[c], ref.reshape(-1, 2), atol=1e-6)  # float32 inside OpenCV: ~1e-9 rel


@pytest.mark.parametrize("fisheye", [False, True])
def test_undistort_inverts_distortion(fisheye, rng):
    rig = make_rig(4, seed=2, fisheye=fisheye)
    pts = rng.uniform([-1, -1, 0], [1, 1, 2], (500, 3))
    cam = rig.to_camera(pts)
    truth = cam[..., :2] / cam[..., 2:]
    np.testing.assert_allclose(rig.undistort(rig.project(pts)), truth, atol=1e-12)


def test_nan_in_nan_out_and_behind_camera():
    cam = _one_camera(dist=(-0.2, 0.05, 0, 0, 0))
    uv = cam.project(np.array([[np.nan, 0, 1], [0, 0, -1.0], [0, 0, 1.0]]))
    assert np.isnan(uv[0, :2]).all() and np.isfinite(uv[0, 2]).all()


def test_shape_and_value_validation():
    with pytest.raises(ShapeError, match=r"K: expected shape \(C=1, 3, 3\), got \(1, 2, 3\)"):
        CameraGroup(("a",), np.zeros((1, 2, 3)), np.zeros((1, 5)), np.zeros((1, 3, 4)), [[10, 10]])
    with pytest.raises(ShapeError, match="dist"):
        CameraGroup(("a",), [np.eye(3)], np.zeros((1, 5)), [np.hstack([np.eye(3), np.zeros((3, 1))])],
                    [[10, 10]], fisheye=True)
    with pytest.raises(ValueError, match="proper rotation"):
        CameraGroup(("a",), [np.eye(3)], np.zeros((1, 5)), [np.hstack([-np.eye(3), np.zeros((3, 1))])], [[10, 10]])
    with pytest.raises(ValueError, match="unique"):
        make_rig(2).subset([0, 0])


def test_arrays_are_copied_and_read_only():
    K = np.array([np.eye(3)])
    cam = CameraGroup(("a",), K, np.zeros((1, 5)), [np.hstack([np.eye(3), np.zeros((3, 1))])], [[10, 10]])
    K[0, 0, 0] = 5.0
    assert cam.K[0, 0, 0] == 1.0
    with pytest.raises(ValueError):
        cam.K[0, 0, 0] = 2.0


def test_centers_and_subset_by_name():
    rig = make_rig(5, seed=3)
    sub = rig.subset(["cam_3", "cam_1"])
    assert sub.names == ("cam_3", "cam_1")
    np.testing.assert_allclose(sub.centers, rig.centers[[3, 1]])
    np.testing.assert_allclose(np.einsum("cij,cj->ci", rig.R, rig.centers) + rig.t, 0, atol=1e-12)

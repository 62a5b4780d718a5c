"""pycolmap's bundle adjuster for :mod:`triangulate.selfcal` (its quirks wrapped here, once).

The rig becomes a COLMAP reconstruction with one image per camera, holding every observation of that camera as
a keypoint, and one 3D point per (frame, joint). Quirks of pycolmap 4.2:

- COLMAP puts the centre of the top-left pixel at (0.5, 0.5), OpenCV at (0, 0): keypoints and principal points
  are shifted by +0.5 going in (and the principal point is not refined, so nothing comes back shifted).
- ``Image.cam_from_world`` is a method; an image needs a frame and a rig (``add_camera_with_trivial_rig``,
  ``add_image_with_trivial_frame``).
- Lenses: OpenCV's 5-coefficient pinhole is COLMAP's ``FULL_OPENCV`` (k4..k6 zero), the fisheye ``OPENCV_FISHEYE``.
- Ceres applies the robust loss to each observation's squared 2D error, scipy to each coordinate's; and COLMAP
  has no per-observation weight, so the confidences are not used (observations below ``score_gate`` are still
  left out).
"""

from __future__ import annotations

import logging

import numpy as np

from capture.cameras.group import CameraGroup

log = logging.getLogger(__name__)

_LOSSES = {"linear": "TRIVIAL", "huber": "HUBER", "soft_l1": "SOFT_L1", "cauchy": "CAUCHY"}


def _camera(pycolmap, cameras: CameraGroup, c: int, camera_id: int):
    K, d = cameras.K[c], cameras.dist[c]
    head = [K[0, 0], K[1, 1], K[0, 2] + 0.5, K[1, 2] + 0.5]
    if cameras.fisheye:
        model, params = "OPENCV_FISHEYE", head + list(d)
    else:
        model, params = "FULL_OPENCV", head + list(d[:5]) + [0.0, 0.0, 0.0]
    w, h = (int(v) for v in cameras.image_wh[c])
    return pycolmap.Camera(model=model, width=w, height=h, params=np.array(params, float), camera_id=camera_id)


def _reconstruction(pycolmap, cameras: CameraGroup, obs):
    rec = pycolmap.Reconstruction()
    index = []  # per camera: the observation indices, in keypoint order
    for c in range(len(cameras)):
        rec.add_camera_with_trivial_rig(_camera(pycolmap, cameras, c, c + 1))
        mine = np.flatnonzero(obs.camera == c)
        index.append(mine)
        image = pycolmap.Image(name=cameras.names[c], keypoints=obs.xy[mine] + 0.5, camera_id=c + 1, image_id=c + 1)
        pose = cameras.cam_from_world[c]
        rec.add_image_with_trivial_frame(image, pycolmap.Rigid3d(pycolmap.Rotation3d(pose[:, :3]), pose[:, 3]))
    slot = np.empty(len(obs.camera), int)
    for mine in index:
        slot[mine] = np.arange(mine.size)
    order = np.argsort(obs.point, kind="stable")
    bounds = np.searchsorted(obs.point[order], np.arange(len(obs.xyz) + 1))
    ids = []
    for p in range(len(obs.xyz)):
        track = pycolmap.Track()
        for m in order[bounds[p]:bounds[p + 1]]:
            track.add_element(int(obs.camera[m]) + 1, int(slot[m]))
        ids.append(rec.add_point3D(obs.xyz[p], track))
    return rec, ids


def solve_colmap(cameras: CameraGroup, obs, conf):
    """Free-gauge bundle adjustment by pycolmap: ``(C, 3, 4)`` poses, ``(C, 2)`` focal factors (fx, fy),
    ``(P, 3)`` points.

    ``obs`` is a :class:`triangulate.selfcal.Observations`, ``conf`` a :class:`triangulate.selfcal.SelfCalConfig`.
    """
    import pycolmap

    from base.files import quiet_fd2

    rec, ids = _reconstruction(pycolmap, cameras, obs)
    options = pycolmap.BundleAdjustmentOptions()
    options.refine_focal_length = conf.refine_focal
    options.refine_principal_point = False
    options.refine_extra_params = False
    options.print_summary = False
    options.ceres.loss_function_type = getattr(pycolmap.LossFunctionType, _LOSSES[conf.robust_loss])
    options.ceres.loss_function_scale = conf.robust_scale_px
    options.ceres.solver_options.max_num_iterations = conf.max_evaluations
    options.ceres.solver_options.num_threads = 1
    with quiet_fd2():  # glog writes its progress straight to fd 2
        pycolmap.bundle_adjustment(rec, options)
    poses = np.stack([rec.image(c + 1).cam_from_world().matrix() for c in range(len(cameras))])
    focal = np.array([rec.camera(c + 1).params[:2] / np.diag(cameras.K[c])[:2] for c in range(len(cameras))])
    xyz = np.stack([rec.point3D(i).xyz for i in ids])
    log.info("pycolmap bundle adjustment: mean reprojection error %.3f px", rec.compute_mean_reprojection_error())
    return poses, focal, xyz

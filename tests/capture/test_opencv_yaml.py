"""OpenCV FileStorage YAML (intri.yml / extri.yml): round trip, a hand-written file, and bad files."""

from __future__ import annotations

import numpy as np
import pytest
from rigs import make_rig

from base.errors import ConfigError
from capture.cameras.opencv_yaml import load_opencv_yaml, save_opencv_yaml

INTRI = """%YAML:1.0
---
names:
   - "left"
K_left: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1000., 0., 640., 0., 1001., 360., 0., 0., 1. ]
dist_left: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -0.1, 0.01, 0., 0., 0. ]
"""
EXTRI = """%YAML:1.0
---
R_left: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ 0., 0., 1.5707963267948966 ]
T_left: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ 0.1, 0.2, 3.0 ]
"""


@pytest.mark.parametrize("fisheye", [False, True])
def test_round_trip(tmp_path, fisheye):
    rig = make_rig(3, seed=2, fisheye=fisheye)
    save_opencv_yaml(rig, tmp_path / "intri.yml", tmp_path / "extri.yml")
    back = load_opencv_yaml(tmp_path / "intri.yml", tmp_path / "extri.yml")
    assert back.names == rig.names and back.fisheye == fisheye
    for attr in ("K", "dist", "cam_from_world", "image_wh"):
        np.testing.assert_allclose(getattr(back, attr), getattr(rig, attr), atol=1e-12)


def test_hand_written_files(tmp_path):
    (tmp_path / "intri.yml").write_text(INTRI)
    (tmp_path / "extri.yml").write_text(EXTRI)
    cams = load_opencv_yaml(tmp_path / "intri.yml", tmp_path / "extri.yml", image_wh=(1280, 720))
    assert cams.names == ("left",) and cams.K[0, 1, 1] == 1001.0
    np.testing.assert_allclose(cams.R[0], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)
    np.testing.assert_allclose(cams.t[0], [0.1, 0.2, 3.0])
    np.testing.assert_allclose(cams.image_wh[0], [1280, 720])
    intrinsics_only = load_opencv_yaml(tmp_path / "intri.yml", image_wh=(1280, 720))
    np.testing.assert_allclose(intrinsics_only.cam_from_world[0], np.eye(3, 4))


def test_bad_files(tmp_path):
    cut = tmp_path / "cut.yml"
    cut.write_text(INTRI[: INTRI.index("dist_left") + 40])
    with pytest.raises(ConfigError, match="cut.yml: dist_left must be an !!opencv-matrix"):
        load_opencv_yaml(cut, image_wh=(1280, 720))
    empty = tmp_path / "empty.yml"
    empty.write_text("")
    with pytest.raises(ConfigError, match="empty"):
        load_opencv_yaml(empty)
    garbage = tmp_path / "garbage.yml"
    garbage.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00binary")
    with pytest.raises(ConfigError, match="garbage.yml: not a valid OpenCV YAML file"):
        load_opencv_yaml(garbage)
    (tmp_path / "intri.yml").write_text(INTRI)
    with pytest.raises(ConfigError, match="no image size for camera 'left'"):
        load_opencv_yaml(tmp_path / "intri.yml")
    (tmp_path / "extri.yml").write_text(EXTRI.replace("T_left", "X_left"))
    with pytest.raises(ConfigError, match="needs R_left .* and T_left"):
        load_opencv_yaml(tmp_path / "intri.yml", tmp_path / "extri.yml", image_wh=(1280, 720))
    with pytest.raises(FileNotFoundError, match="missing.yml"):
        load_opencv_yaml(tmp_path / "missing.yml")

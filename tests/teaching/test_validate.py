"""``teach validate`` checks content: a clean motion passes; swapped legs for part of a clip, mislabelled joints,
a frame rate stored too low, missing joints, jitter and inconsistent quality arrays are each flagged by name."""

from __future__ import annotations

import numpy as np
import pytest
from cli import mitori

from base.joints import COCO17
from teaching import ops
from teaching.config import TeachConfig
from teaching.teaching_set import TeachingSet
from teaching.validate import label_swaps
from triangulate import Motion3D


@pytest.fixture(scope="module")
def swing():
    from mitori.synthetic import batting_swing, body_proportions

    return batting_swing(body_proportions(1.78), duration_s=2.0)


def _with(motion: Motion3D, xyz=None, fps=None, name="m") -> Motion3D:
    return Motion3D(motion.xyz if xyz is None else xyz, motion.joint_names, fps or motion.fps, name)


def _findings(tmp_path, motion: Motion3D, **add) -> list[str]:
    path = tmp_path / f"{motion.name}.h5"
    ops.add(path, motion, **add)
    return ops.validate(path)


def test_a_clean_motion_passes(tmp_path, swing):
    assert _findings(tmp_path, swing) == []


def test_legs_swapped_for_part_of_the_clip_are_flagged(tmp_path, swing):
    xyz = swing.xyz.copy()
    left = [COCO17.index(j) for j in ("left_hip", "left_knee", "left_ankle")]
    right = [COCO17.index(j) for j in ("right_hip", "right_knee", "right_ankle")]
    xyz[40:70, left + right] = swing.xyz[40:70, right + left]          # frames 40-69 labelled the other way
    found = _findings(tmp_path, _with(swing, xyz, name="swapped"))
    assert any("hip axis points against the shoulder axis in 30 frames (40, 41," in f for f in found), found
    swaps = [f for f in found if "label swaps" in f]
    assert swaps and "left_knee/right_knee at frame 40" in swaps[0] and "at frame 70" in swaps[0], found
    assert all(f.startswith("motion 'swapped': ") for f in found)
    assert label_swaps(swing.xyz, COCO17) == []                         # the clean swing: none


def test_mislabelled_joints_break_bone_lengths(tmp_path, swing):
    # elbows and wrists read in each other's place (as a layout read as another mixes joints up)
    order = list(range(17))
    for a, b in (("left_elbow", "right_wrist"), ("right_knee", "left_ankle")):
        order[COCO17.index(a)], order[COCO17.index(b)] = COCO17.index(b), COCO17.index(a)
    found = _findings(tmp_path, _with(swing, swing.xyz[:, order], name="mixed"))
    assert any("bone left_shoulder-left_elbow is off its median length" in f for f in found), found


def test_a_frame_rate_stored_too_low_is_flagged(tmp_path, swing):
    found = _findings(tmp_path, _with(swing, fps=6.0, name="slow"))     # a 60 fps capture stored as 6 fps
    assert any("frame rate 6 fps is outside 10-2000" in f for f in found), found
    speed = _findings(tmp_path, Motion3D(swing.xyz * 10, COCO17, 60.0, "big"))   # cm read as mm x 10: 10x as fast
    assert any("99th percentile" in f and "units too large" in f for f in speed), speed


def test_missing_joints_and_jitter(tmp_path, swing, rng):
    xyz = swing.xyz.copy()
    xyz[rng.random(len(xyz)) < 0.4, COCO17.index("left_wrist")] = np.nan
    found = _findings(tmp_path, _with(swing, xyz, name="holes"))
    assert any(f.startswith("motion 'holes': left_wrist is missing in") and "limit 20%" in f for f in found), found
    noisy = swing.xyz + rng.normal(0, 0.012, swing.xyz.shape)          # 12 mm noise: ~46 mm second differences
    found = _findings(tmp_path, _with(swing, noisy, name="noisy"))
    assert any("jitter by" in f and "limit 20 mm" in f for f in found), found
    loose = TeachConfig.model_validate({"checks": {"max_jitter_mm": 60.0, "bone_floor_mm": 80.0}})
    assert not [f for f in ops.validate(tmp_path / "noisy.h5", conf=loose) if "jitter" in f]


def test_quality_arrays_must_agree_with_their_joints(tmp_path, swing):
    xyz = swing.xyz.copy()
    xyz[5, 3] = np.nan
    used = np.full(xyz.shape[:2], 3.0)                                  # says joint 3 of frame 5 was triangulated
    used[7, 2] = 1.0                                                    # and one point from a single camera
    found = _findings(tmp_path, _with(swing, xyz, name="q"), quality={"cameras_used": used})
    assert "motion 'q': quality 'cameras_used' has values where the joint is missing (1 cells)" in found
    assert "motion 'q': quality 'cameras_used' has values below 2 where the joint was reconstructed" in found


def test_cli_exit_codes_and_thresholds_from_a_run_config(tmp_path, swing):
    ops.add(tmp_path / "ok.h5", swing)
    proc = mitori("teach", "validate", tmp_path / "ok.h5")
    assert proc.returncode == 0 and proc.stdout.strip().endswith("ok")
    ops.add(tmp_path / "bad.h5", _with(swing, fps=6.0, name="slow"))
    proc = mitori("teach", "validate", tmp_path / "bad.h5")
    assert proc.returncode == 1 and "motion 'slow': frame rate 6 fps" in proc.stdout
    (tmp_path / "run.toml").write_text("[teach.checks]\nmin_fps = 5.0\n")
    assert mitori("teach", "validate", tmp_path / "bad.h5", "--config", tmp_path / "run.toml").returncode == 0
    (tmp_path / "typo.toml").write_text("[teach.checks]\nmin_fpss = 5.0\n")
    proc = mitori("teach", "validate", tmp_path / "bad.h5", "--config", tmp_path / "typo.toml")
    assert proc.returncode == 2 and "min_fps" in proc.stderr
    with TeachingSet(tmp_path / "ok.h5") as ts:
        assert ts.motion_names == ("swing",)

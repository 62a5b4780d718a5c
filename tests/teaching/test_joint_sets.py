"""Teaching sets hold the joints their motions have: limbs-only and pelvis/neck motions are added and matched (at
the teaching/match boundary, with the current matcher), a lacking joint is refused by name, sets with different
joint sets merge, and version 1 files are read and migrated."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
from cli import mitori

from base.joints import COCO17, LIMB_JOINTS
from teaching import ops
from teaching.config import TeachConfig
from teaching.teaching_set import SCHEMA_VERSION, TeachingSet
from triangulate import Motion3D


def _subset(motion: Motion3D, joints, name: str) -> Motion3D:
    return Motion3D(motion.xyz[:, [motion.joint_names.index(j) for j in joints]], tuple(joints), motion.fps, name)


@pytest.fixture(scope="module")
def motions():
    """A jumping jack with the 12 limb joints only, and a batting swing with pelvis and neck too."""
    from mitori.synthetic import batting_swing, body_proportions
    from mitori.synthetic.broadcast import jumping_jack

    jack = jumping_jack(body_proportions(1.75), name="jack")
    swing = batting_swing(body_proportions(1.80), duration_s=1.5, name="swing")
    hips = (swing.joint("left_hip") + swing.joint("right_hip")) / 2
    neck = (swing.joint("left_shoulder") + swing.joint("right_shoulder")) / 2
    torso = Motion3D(np.concatenate([swing.xyz, hips[:, None], neck[:, None]], 1), COCO17 + ("pelvis", "neck"),
                     swing.fps, "swing")
    return {"full": {"jack": jack, "swing": swing},
            "jack": _subset(jack, LIMB_JOINTS, "jack"),
            "swing": _subset(torso, ("neck", "pelvis") + LIMB_JOINTS, "swing")}


def test_limb_and_torso_motions_are_added_and_matched(tmp_path, motions):
    from match.matcher import match_clicks
    from match.result import Clicks
    from mitori.synthetic.broadcast import make_query

    path = tmp_path / "set.h5"
    for name in ("jack", "swing"):
        row = ops.add(path, motions[name])
        assert row["kept"] == motions[name].n_frames
    info = {r["motion"]: r["joints"] for r in ops.info(path)}
    assert info == {"jack": list(LIMB_JOINTS), "swing": list(LIMB_JOINTS + ("neck", "pelvis"))}
    with TeachingSet(path) as ts:
        library = ts.library()
    assert library.joint_names == LIMB_JOINTS + ("neck", "pelvis")
    assert np.isnan(library.xyz[library.motion_index == 0][:, -2:]).all()          # the jack has no neck, pelvis
    rng = np.random.default_rng(14)
    for motion, frame in (("jack", 37), ("swing", 52)):
        q = make_query(rng, motions["full"][motion], frame, noise_px=0.0, max_missing=0, swap_rate=0.0)
        result = match_clicks(library, Clicks(q.names, q.xy, np.array(q.image_wh)))
        assert result.ok and result.motion == motion, result.reason
        assert abs(result.teaching_frame - frame) <= 1                             # noise-free: the frame itself
        assert set(result.joint_names) == set(LIMB_JOINTS) | {"neck", "pelvis"}


def test_a_lacking_joint_is_refused_with_exactly_its_name(tmp_path, motions):
    no_wrist = _subset(motions["jack"], [j for j in LIMB_JOINTS if j != "left_wrist"], "nw")
    with pytest.raises(ValueError, match=r"motion 'nw' lacks joints \['left_wrist'\] that duplicate removal over 8 "
                                         r"parts needs; it has"):
        ops.add(tmp_path / "set.h5", no_wrist)
    with pytest.raises(ValueError, match=r"lacks joints \['left_wrist'\] that matching with 8 parts needs"):
        ops.add(tmp_path / "set.h5", no_wrist, match_parts=8)
    assert not (tmp_path / "set.h5").exists() or ops.info(tmp_path / "set.h5") == []
    four = ops.add(tmp_path / "set.h5", no_wrist, match_parts=4, dedup=TeachConfig(dedup_parts=4))
    assert four["joints"] == tuple(j for j in LIMB_JOINTS if j != "left_wrist")      # the 4 parts need no wrists
    nan = motions["jack"].xyz.copy()
    nan[:, LIMB_JOINTS.index("right_knee")] = np.nan
    with pytest.raises(ValueError, match=r"lacks joints \['right_knee'\] .* \(\['right_knee'\] are NaN in every"):
        ops.add(tmp_path / "set.h5", Motion3D(nan, LIMB_JOINTS, 60.0, "nan"))


def test_the_cli_names_the_lacking_joint_in_one_line(tmp_path, motions):
    from triangulate.formats import write_motion

    src = write_motion(_subset(motions["jack"], LIMB_JOINTS[:-1], "x"), tmp_path / "x.c3d")
    proc = mitori("teach", "add", tmp_path / "set.h5", src)
    assert proc.returncode == 1 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert "lacks joints ['right_ankle'] that matching with 8 parts needs" in proc.stderr
    ok = mitori("teach", "add", tmp_path / "set.h5", write_motion(motions["jack"], tmp_path / "jack.c3d"))
    assert ok.returncode == 0 and "detected up z" in ok.stdout, ok.stderr
    info = mitori("teach", "info", tmp_path / "set.h5").stdout
    assert f"joints of jack: {' '.join(LIMB_JOINTS)}" in info


def test_sets_with_different_joint_sets_merge(tmp_path, motions):
    ops.add(tmp_path / "a.h5", motions["jack"])
    ops.add(tmp_path / "b.h5", motions["full"]["swing"])
    assert ops.merge([tmp_path / "a.h5", tmp_path / "b.h5"], tmp_path / "m.h5") == ["jack", "swing"]
    with TeachingSet(tmp_path / "m.h5") as ts:
        assert ts.joint_names == COCO17                      # the union, in the canonical order
        assert ts.read_motion("jack").motion.joint_names == LIMB_JOINTS
        library = ts.library()
    np.testing.assert_array_equal(library.xyz[: motions["jack"].n_frames, 5:], motions["jack"].xyz)
    assert np.isnan(library.xyz[: motions["jack"].n_frames, :5]).all()          # no face joints in the jack


def test_version_1_files_are_read_and_migrated(tmp_path, motions):
    path = tmp_path / "old.h5"
    ops.add(path, motions["full"]["jack"])
    with h5py.File(path, "r+") as h5:
        h5.attrs["schema_version"] = 1                       # version 1: the same layout, one joint set
    before = ops.info(path)
    assert before[0]["schema_version"] == 1 and before[0]["joints"] == list(COCO17)
    assert "mitori teach migrate upgrades it" in mitori("teach", "info", path).stdout
    assert ops.migrate(path) == (1, SCHEMA_VERSION) and ops.migrate(path) == (SCHEMA_VERSION, SCHEMA_VERSION)
    after = ops.info(path)
    assert after[0]["schema_version"] == SCHEMA_VERSION and {**after[0], "schema_version": 1} == before[0]
    with h5py.File(path, "r+") as h5:
        h5.attrs["schema_version"] = 1
    ops.add(path, motions["jack"], name="limbs")            # any write upgrades too
    with TeachingSet(path) as ts:
        assert ts.schema_version == SCHEMA_VERSION and ts.motion_names == ("jack", "limbs")

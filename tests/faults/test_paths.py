"""Defect 1: an output that is an input, however it is spelled, is refused before any work (exit 2), and the
input survives byte for byte."""

from __future__ import annotations

import os
import shutil

import pytest
from fault_world import attack

SPELLINGS = ("plain", "dot", "absolute", "updown", "symlink", "hardlink")


def spell(work, name: str, how: str) -> str:
    """``name`` in ``work`` written another way (the case runs with ``work`` as the current folder)."""
    if how == "plain":
        return name
    if how == "dot":
        return f"./{name}"
    if how == "absolute":
        return str(work / name)
    if how == "updown":
        (work / "sub").mkdir(exist_ok=True)
        return f"sub/../{name}"
    alias = work / f"{how}_{name}"
    if how == "symlink":
        alias.symlink_to(name)
    else:
        os.link(work / name, alias)
    return alias.name


@pytest.fixture
def here(work, monkeypatch):
    monkeypatch.chdir(work)
    return work


CASES = {
    "match_over_set": (lambda o: ["match", "T.h5", "A.json", "-o", o], "T.h5"),
    "match_over_clicks": (lambda o: ["match", "T.h5", "A.json", "-o", o], "A.json"),
    "export_over_set": (lambda o: ["teach", "export", "T.h5", "swing", "-o", o], "T.h5"),
    "merge_over_input": (lambda o: ["teach", "merge", "T.h5", "B.h5", "-o", o], "B.h5"),
    "merge_over_first": (lambda o: ["teach", "merge", "T.h5", "B.h5", "-o", o], "T.h5"),
    "add_set_to_itself": (lambda o: ["teach", "add", "T.h5", o], "T.h5"),
    "add_into_motion": (lambda o: ["teach", "add", o, "m.npz"], "m.npz"),
    "triangulate_over_tracks": (lambda o: ["triangulate", "--calibration", "calib.toml", "--keypoints", "k.npz",
                                           "-o", o], "k.npz"),
    "triangulate_over_calibration": (lambda o: ["triangulate", "--calibration", "calib.toml", "--keypoints",
                                                "k.npz", "-o", o], "calib.toml"),
    "sync_over_calibration": (lambda o: ["sync", "--calibration", "calib.toml", "--keypoints", "k.npz", "-o", o],
                              "calib.toml"),
    "sync_over_tracks": (lambda o: ["sync", "--calibration", "calib.toml", "--keypoints", "k.npz", "-o", o],
                         "k.npz"),
}


@pytest.mark.parametrize("how", SPELLINGS)
@pytest.mark.parametrize("case", sorted(CASES))
def test_output_that_is_an_input_is_refused(here, case, how):
    argv, victim = CASES[case]
    target = spell(here, victim, how)
    attack(here, argv(target), 2, "is also an input")


@pytest.mark.parametrize("how", ("plain", "dot", "absolute", "updown"))
def test_the_triangulation_report_never_overwrites_a_keypoint_file(here, how):
    """``-o cam_0.npz`` writes its report to ``cam_0.json``: here the first camera's COCO keypoints."""
    out = {"plain": "cam_0.npz", "dot": "./cam_0.npz", "absolute": str(here / "cam_0.npz"),
           "updown": "sub/../cam_0.npz"}[how]
    (here / "sub").mkdir(exist_ok=True)
    attack(here, ["triangulate", "--calibration", "calib.toml", "--keypoints", "cam_0.json", "cam_1.json",
                  "cam_2.json", "-o", out], 2, "cam_0.json", "is also an input")


@pytest.mark.parametrize("moved", ("keypoints", "annotations"))
def test_a_run_step_never_writes_over_its_own_input(here, moved):
    """``out_dir = "."``: the trial's keypoints at ``motions/swing.npz`` (or the clicks at ``match/A.json``) are
    where the step writes its output."""
    text = (here / "session.toml").read_text().replace("figures = false", 'figures = false\nout_dir = "."')
    if moved == "keypoints":
        (here / "motions").mkdir()
        shutil.copy(here / "k.npz", here / "motions/swing.npz")
        text = text.replace('keypoints = "k.npz"', 'keypoints = "motions/swing.npz"')
    else:
        (here / "match").mkdir()
        shutil.copy(here / "A.json", here / "match/A.json")
        text = text.replace('annotations = ["A.json"]', 'annotations = ["match/A.json"]')
    (here / "session.toml").write_text(text)
    attack(here, ["run", "session.toml"], 2, "is also an input")

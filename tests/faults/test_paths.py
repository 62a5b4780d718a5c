"""Defect 1: an output that is an input, however it is spelled, is refused before any work (exit 2), and the
input survives byte for byte."""

from __future__ import annotations

import os
import re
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


# --- defect 11: match figures, named per clip id and covered by the run's stamp ----------------------------
def _fake_plots(monkeypatch):
    """Figures as tiny files written like the real ones (atomically, into the same paths): rendering PNGs costs
    ~0.25 s a frame and is not what these cases check."""
    import match.figures as figures
    from base.files import write_text_atomic

    def fake(kind):
        def plot(result, *args):
            write_text_atomic(args[-1], f"{kind} {result.clip!r} {result.query_frame}\n")
            return args[-1]
        return plot

    for kind in ("scores", "clicks", "pose"):
        monkeypatch.setattr(figures, f"plot_{kind}", fake(kind))


CLIPS = ("a b", "a_b", "a/b", "a:b", "../up", ".hidden", "A_B", "x" * 300, "")


def test_similar_clip_ids_never_share_a_figure(here, monkeypatch):
    """Clip ids that sanitise alike (``a b``, ``a/b``, ``a:b`` all become ``a_b``), differ only in case, climb out
    (``../up``), start with a dot or are too long for a file name: one safe, distinct set of pictures each, in
    the figures folder itself (these overwrote each other's PNGs, and a 300-character id failed to write)."""
    import json

    _fake_plots(monkeypatch)
    doc = json.loads((here / "A.json").read_text())
    doc["frames"] = [dict(doc["frames"][0], clip=clip) for clip in CLIPS]
    (here / "A.json").write_text(json.dumps(doc))
    from mitori.cli import main

    assert main(["match", "T.h5", "A.json", "-o", "r.json", "--figures", "figs"]) == 0
    names = sorted(p.name for p in (here / "figs").iterdir())
    assert len(names) == 3 * len(CLIPS) and len({n.casefold() for n in names}) == len(names), names
    assert all(re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.-]*\.png", n) and len(n) < 120 for n in names), names
    assert [p for p in here.rglob("*") if p.is_file() and "figs" in p.parts and p.parent != here / "figs"] == []
    assert "a_b_frame000005_scores.png" in names and "clip_frame000005_pose.png" in names   # safe ids kept
    texts = {(here / "figs" / n).read_text() for n in names if n.endswith("_scores.png")}
    assert texts == {f"scores {c!r} 5\n" for c in CLIPS}                   # each clip's own picture, none lost
    from match.figures import safe_clip_name

    assert safe_clip_name("a b") != safe_clip_name("a/b") and re.fullmatch(r"a_b-[0-9a-f]{8}", safe_clip_name("a b"))


def _run(capsys):
    from mitori.cli import main

    assert main(["run", "session.toml"]) == 0
    return {line.split()[1]: line.split()[0] for line in capsys.readouterr().out.splitlines()
            if line.split()[:1] in (["run"], ["skip"])}


def test_deleted_figures_are_regenerated_by_the_next_run(here, monkeypatch, capsys):
    """The match step's stamp covers the figures folder: a deleted or edited picture, or a temporary file a
    SIGKILL left there, reruns the step (it was "up to date" with the picture gone)."""
    _fake_plots(monkeypatch)
    (here / "session.toml").write_text((here / "session.toml").read_text().replace("figures = false",
                                                                                  "figures = true"))
    figs = here / "mitori-out/figures/A"
    assert _run(capsys)["match:A"] == "run"
    pictures = sorted(p.name for p in figs.iterdir())
    assert len(pictures) == 6 and _run(capsys)["match:A"] == "skip"
    (figs / pictures[0]).unlink()
    assert _run(capsys) == {"triangulate:swing": "skip", "teach": "skip", "match:A": "run"}
    assert sorted(p.name for p in figs.iterdir()) == pictures and _run(capsys)["match:A"] == "skip"
    (figs / f".{pictures[1]}.k1ll3d.tmp").write_bytes(b"\x89PNG half")          # what a SIGKILL leaves
    assert _run(capsys)["match:A"] == "run"
    assert sorted(p.name for p in figs.iterdir()) == pictures and _run(capsys)["match:A"] == "skip"
    shutil.rmtree(figs)
    assert _run(capsys)["match:A"] == "run" and sorted(p.name for p in figs.iterdir()) == pictures

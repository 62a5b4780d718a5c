"""``mitori demo`` (run once per test session, see ``tests/conftest.py``): its known answers, reruns that skip
everything, the resolved config, a change that reruns downstream, and the match command on its outputs."""

from __future__ import annotations

import hashlib
import json

from cli import mitori, one_clean_error_line

from mitori.cli import main

#: The demo's steps: 6 x detect, calibrate, 2 x triangulate, teach, match.
N_STEPS = 11
DOWNSTREAM = ["triangulate:swing", "triangulate:squat", "teach", "match:broadcast_clicks"]
OUTPUTS = ("motions/swing.npz", "motions/squat.npz", "teaching.h5", "match/broadcast_clicks.json",
           "calibration.toml", "calibration_report/report.json")


def test_demo_known_answers(demo_run):
    # Measured on the default scene: mean 3D error 1.5 mm (1 px noise, 1 % gross outliers, robust DLT on the
    # calibrated rig); the query frame (mid-swing) is found within a frame. Bounds are the issue's.
    out, summary = demo_run
    assert summary["steps_run"] == N_STEPS
    assert summary["triangulation"]["mean_error_mm"] < 10.0
    assert summary["match"]["ok"] and summary["match"]["chosen_motion"] == "swing"
    assert summary["match"]["frame_error"] <= 3
    assert summary["teaching"]["motions"] == 2
    assert 0 < summary["teaching"]["frames"] <= summary["teaching"]["original_frames"]
    # a differently proportioned body: the chosen pose is close, not identical (measured 34 mm)
    assert summary["match"]["pa_mpjpe_mm"] < 60.0
    # calibrated from rendered ChArUco boards (blur, noise, lens distortion); measured 0.11 px, 0.07 %, 0.058 deg,
    # 3.4 mm worst camera against the true rig; bounds with ~2-3x room
    c = summary["calibration"]
    assert c["rms_px"] < 0.3 and c["focal_error_pct"] < 0.2 and c["rotation_error_deg"] < 0.15
    assert c["center_error_mm"] < 10.0
    for name in OUTPUTS + ("config.resolved.toml", "truth/calibration.toml"):
        assert (out / name).is_file()


def test_rerun_with_the_resolved_config_skips_everything(demo_run, caplog):
    """A second demo regenerates bit-identical inputs (the board views it checks against their manifest, see
    the next test) and, with the resolved config, the very same config: every stamp matches and nothing runs
    (the numbers and outputs come out the same)."""
    out, summary = demo_run
    before = {name: (out / name).read_bytes() for name in OUTPUTS}
    views = {p: p.stat().st_mtime_ns for p in (out / "inputs/boards").glob("*/*.png")}
    with caplog.at_level("INFO", logger="mitori.demo.run"):
        assert main(["demo", "--out", str(out), "--config", str(out / "config.resolved.toml")]) == 0
    assert "are up to date" in caplog.text
    assert len(views) == 360 and {p: p.stat().st_mtime_ns for p in views} == views
    again = json.loads((out / "summary.json").read_text())
    assert again["steps_run"] == 0
    assert dict(again, elapsed_s=0, steps_run=0) == dict(summary, elapsed_s=0, steps_run=0)
    assert {name: (out / name).read_bytes() for name in OUTPUTS} == before


def test_board_views_on_disk_are_what_the_renderer_gives(demo_run):
    """The views a rerun trusts (by their manifest) are the renderer's output bit for bit: two views of two
    cameras rendered again here give the very bytes on disk (rendering is deterministic)."""
    from capture.calibration.run import board_from_config
    from mitori.config import load_config
    from mitori.demo.run import DEMO_BOARD, encode_view
    from mitori.synthetic import demo_scene
    from mitori.synthetic.board_views import render_charuco_views

    out, _ = demo_run
    config = load_config(out / "config.resolved.toml")
    views = render_charuco_views(demo_scene(config.demo.seed).rig, board_from_config(
        config.calibrate.model_copy(update=DEMO_BOARD)), config.demo.board_views, seed=config.demo.seed, blur=0.8,
        noise=2.0, floor_view=True)
    names = list(views.images)
    for name, v in ((names[0], 0), (names[-1], config.demo.board_views - 1)):
        assert encode_view(views.images[name][v]) == (out / "inputs/boards" / name / f"view_{v:03d}.png").read_bytes()


def test_board_views_are_trusted_only_as_the_manifest_records_them(tmp_path):
    from mitori.demo.run import _board_images_current

    (tmp_path / "cam_0").mkdir()
    (tmp_path / "cam_0/view_000.png").write_bytes(b"view")
    manifest = {"key": "k", "cameras": ["cam_0"], "files": {"cam_0/view_000.png": hashlib.blake2b(b"view").hexdigest()}}
    assert _board_images_current(tmp_path, "k") is None                                # no manifest
    (tmp_path / "manifest.json").write_text(json.dumps(manifest))
    assert _board_images_current(tmp_path, "k") == {"cam_0": [str(tmp_path / "cam_0")]}
    assert _board_images_current(tmp_path, "other settings") is None
    (tmp_path / "cam_0/view_000.png").write_bytes(b"edited")
    assert _board_images_current(tmp_path, "k") is None
    (tmp_path / "cam_0/view_000.png").unlink()
    assert _board_images_current(tmp_path, "k") is None
    (tmp_path / "manifest.json").write_text("[1, 2")
    assert _board_images_current(tmp_path, "k") is None


def test_a_change_reruns_downstream_and_changing_back_gives_the_same_bytes(demo_run, capsys, tmp_path):
    out, _ = demo_run
    resolved = tmp_path / "demo.toml"                  # a run rewrites out/config.resolved.toml: keep the demo's
    resolved.write_bytes((out / "config.resolved.toml").read_bytes())
    before = {name: (out / name).read_bytes() for name in OUTPUTS + ("config.resolved.toml",)}
    # (figures off for the changed run: drawing them is half a match step's time, and the run back draws them)
    assert main(["run", str(resolved), "--set", "triangulate.gauss_newton_iters=0", "--set", "run.figures=false"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[1] for line in lines if line.startswith("run ")] == DOWNSTREAM
    assert any(line.startswith("skip") and "calibrate" in line for line in lines)
    assert (out / "motions/swing.npz").read_bytes() != before["motions/swing.npz"]
    # back to the demo's own config: the same steps rerun and write the very same bytes (deterministic outputs)
    assert main(["run", str(resolved)]) == 0
    assert f"{len(DOWNSTREAM)} of {N_STEPS} steps ran" in capsys.readouterr().out
    assert {name: (out / name).read_bytes() for name in before} == before


def test_match_command_and_bad_annotations(demo_run, tmp_path):
    out, summary = demo_run
    proc = mitori("match", out / "teaching.h5", out / "inputs/broadcast_clicks.json", "-o", tmp_path / "r.json")
    assert proc.returncode == 0, proc.stderr
    assert f"motion swing frame {summary['match']['chosen_frame']}" in proc.stdout
    bad = tmp_path / "bad.json"
    doc = json.loads((out / "inputs/broadcast_clicks.json").read_text())
    doc["frames"][0]["points"]["left_sholder"] = doc["frames"][0]["points"].pop("left_shoulder")
    bad.write_text(json.dumps(doc))
    proc = mitori("match", out / "teaching.h5", bad, "-o", tmp_path / "r2.json")
    one_clean_error_line(proc, 1, str(bad), "did you mean 'left_shoulder'")
    assert not (tmp_path / "r2.json").exists()
    junk = tmp_path / "junk.h5"
    junk.write_bytes(b"\x89HDF\r\n\x1a\n" + b"\0" * 20)
    one_clean_error_line(mitori("match", junk, out / "inputs/broadcast_clicks.json", "-o", tmp_path / "r3.json"),
                         1, str(junk), "not a readable HDF5 file")

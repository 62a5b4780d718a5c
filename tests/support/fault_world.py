"""The fault suite's world (tests/faults) and its one check.

``world`` (built once per session) holds small, valid inputs of every kind the CLI reads: a teaching set, an
annotation file, a calibration, keypoints in each format, motion files. Each case copies it into its own folder,
breaks one thing, runs ``mitori`` in this process, and :func:`attack` asserts what every case must hold: the
exit code, one line on stderr naming the file, no traceback, every input byte-identical, no output left half
written (absent, or as it was), no temporary file left, and no child process left running.
"""

from __future__ import annotations

import multiprocessing
from pathlib import Path

import numpy as np
from cli import mitori

from base.joints import COCO17, LIMB_JOINTS

CAMERAS = ("cam_0", "cam_1", "cam_2")


def write_world(root: Path) -> None:
    from capture.keypoints.tracks2d import save_tracks_npz
    from match.annotations import AnnotatedFrame, Annotations, save_annotations
    from match.result import Clicks
    from mitori.synthetic import batting_swing, body_proportions, broadcast_camera, observe, ring_rig, squat
    from teaching.teaching_set import TeachingSet
    from triangulate.formats import write_motion
    from triangulate.motion import Motion3D

    body = body_proportions(1.75)
    swing = batting_swing(body, seed=0, name="swing")
    swing = Motion3D(swing.xyz[60:90], swing.joint_names, swing.fps, "swing")
    crouch = squat(body, seed=0, name="squat")
    crouch = Motion3D(crouch.xyz[:30], crouch.joint_names, crouch.fps, "squat")
    with TeachingSet(root / "T.h5", "w") as ts:
        ts.add_motion(swing)
        ts.add_motion(crouch)
    with TeachingSet(root / "B.h5", "w") as ts:
        ts.add_motion(Motion3D(swing.xyz, swing.joint_names, swing.fps, "other"))
    camera = broadcast_camera()
    rows = [COCO17.index(j) for j in LIMB_JOINTS]
    frames = tuple(AnnotatedFrame(Clicks(LIMB_JOINTS, camera.project(swing.xyz[k, rows])[0], camera.image_wh[0],
                                         frame=k), clip="c1") for k in (5, 9))
    save_annotations(Annotations(tuple(camera.image_wh[0]), 60.0, frames), root / "A.json")
    rig = ring_rig(3, seed=0)
    rig.save(root / "calib.toml")
    tracks = observe(rig, swing, noise_px=0.5, seed=1)
    save_tracks_npz(tracks, root / "k.npz")
    for c, name in enumerate(CAMERAS):            # COCO results lists, one per camera (named as the cameras)
        entries = []
        for f in range(tracks.n_frames):
            kp = []
            for j in range(len(tracks.joint_names)):
                x, y = tracks.xy[c, f, j]
                kp += [0.0, 0.0, 0.0] if np.isnan(x) else [float(x), float(y), float(tracks.score[c, f, j])]
            entries.append({"image_id": f, "keypoints": kp, "score": 1.0})
        import json

        (root / f"{name}.json").write_text(json.dumps(entries))
    write_keypoint_files(root, tracks)
    write_motion(swing, root / "m.trc")
    write_motion(swing, root / "m.npz")
    (root / "session.toml").write_text(
        '[run]\nfigures = false\nworkers = 1\n[inputs]\ncalibration = "calib.toml"\nannotations = ["A.json"]\n'
        '[[inputs.trials]]\nname = "swing"\nkeypoints = "k.npz"\n')


def write_keypoint_files(root: Path, tracks) -> None:
    """Per camera: a plain CSV, a DeepLabCut CSV and an OpenPose folder (into ``root/keypoints``, which only the
    reader cases copy)."""
    root = root / "keypoints"
    root.mkdir()
    for c, name in enumerate(CAMERAS):            # plain CSVs, DeepLabCut CSVs and OpenPose folders per camera
        joints = tracks.joint_names
        rows = [",".join(["frame"] + [f"{j}_{k}" for j in joints for k in ("x", "y", "score")])]
        dlc = [",".join(["scorer"] + ["mitori"] * 3 * len(joints)),
               ",".join(["bodyparts"] + [j for j in joints for _ in range(3)]),
               ",".join(["coords"] + ["x", "y", "likelihood"] * len(joints))]
        folder = root / f"op_{name}"
        folder.mkdir()
        for f in range(tracks.n_frames):
            cells = []
            for j in range(len(joints)):
                x, y = tracks.xy[c, f, j]
                cells += ["", "", "0"] if np.isnan(x) else [f"{x:.4f}", f"{y:.4f}", f"{tracks.score[c, f, j]:.3f}"]
            rows.append(",".join([str(f)] + cells))
            dlc.append(",".join([f"img{f:04d}.png"] + cells))
            flat = [0.0 if not v else float(v) for v in cells]
            import json as _json

            (folder / f"{name}_{f:012d}_keypoints.json").write_text(_json.dumps(
                {"version": 1.3, "people": [{"pose_keypoints_2d": flat}]}))
        (root / f"{name}.csv").write_text("\n".join(rows) + "\n")
        (root / f"{name}_dlc.csv").write_text("\n".join(dlc) + "\n")


def snapshot(root: Path) -> dict[str, bytes | str]:
    """Every file under ``root``: bytes of regular files, the target of symlinks (not followed)."""
    out: dict[str, bytes | str] = {}
    for p in sorted(root.rglob("*")):
        rel = str(p.relative_to(root))
        if p.is_symlink():
            out[rel] = "-> " + str(p.readlink())
        elif p.is_file():
            out[rel] = p.read_bytes()
    return out


def attack(root: Path, argv, code: int, *needles: str, outputs=(), changed=(), stdout_report=False):
    """Run ``mitori ARGV`` and check what every fault case must hold (see the module docstring).

    Args:
        root: the case's folder; every file in it is an input unless listed in ``outputs`` or ``changed``.
        code: the expected exit code.
        needles: strings the one error line must contain (the file's name among them).
        outputs: files (relative to ``root``) the command may create; on failure they must not exist.
        changed: files the command may legitimately rewrite (a successful case).
        stdout_report: the command reports its findings on stdout and exits ``code`` with nothing on stderr
            (``teach validate``), or fails with one line on stderr.
    """
    before = snapshot(root)
    children = set(multiprocessing.active_children())
    proc = mitori(*[str(a) for a in argv])
    assert proc.returncode == code, (proc.returncode, proc.stderr, proc.stdout)
    assert "Traceback" not in proc.stderr and "Exception ignored" not in proc.stderr, proc.stderr
    lines = [ln for ln in proc.stderr.strip().splitlines() if not ln.startswith("WARNING")]
    if stdout_report and not lines:
        lines = [proc.stdout.strip().splitlines()[0]]      # the first finding names the file
    elif code != 0:
        assert len(lines) == 1 and lines[0].startswith("mitori: "), proc.stderr
    if code != 0:
        for needle in needles:
            assert needle in lines[0], (needle, lines[0])
    after = snapshot(root)
    allowed = {str(o) for o in (*outputs, *changed)}
    for rel, content in before.items():
        if rel not in allowed:
            assert after.get(rel) == content, f"{rel} changed or vanished"
    new = set(after) - set(before)
    assert not [n for n in after if n.endswith(".tmp") and n not in allowed], sorted(after)
    if code != 0:
        assert not (new - {n for n in new if n.endswith(".lock")}), f"failed, yet wrote {sorted(new)}"
    assert set(multiprocessing.active_children()) <= children, "child processes left running"
    return proc


def forked(case) -> None:
    """Run ``case()`` in a forked child and fail if it failed, crashed or hung.

    Disk-full cases run so: after HDF5 failed to close a file on a full disk, the library's state is not safe to
    reuse in the same process (a later, unrelated HDF5 call in the test process segfaulted), while the CLI's
    process ends after the failure anyway. The child then closes every HDF5 object as interpreter exit would,
    so a crash at shutdown fails the case too."""
    import gc
    import os
    import sys
    import traceback

    # the test process's objects go to the permanent generation first: the child's collections then visit only
    # what the case made, instead of touching (and so copying, page by page) the whole inherited heap
    gc.freeze()
    pid = -1
    try:
        pid = os.fork()
    finally:
        if pid != 0:
            gc.unfreeze()
    if pid == 0:
        code = 0
        try:
            case()
            gc.collect()
            import h5py

            h5py._objects.nonlocal_close()          # what h5py's atexit does: every object still open
        except BaseException:                        # noqa: BLE001 - reported to the parent through the exit code
            traceback.print_exc(file=sys.__stderr__)
            code = 1
        finally:
            sys.__stderr__.flush()
            os._exit(code)
    _, status = os.waitpid(pid, 0)
    assert os.WIFEXITED(status), f"the case crashed (signal {os.WTERMSIG(status)})"
    assert os.WEXITSTATUS(status) == 0, "the case failed in its child (its traceback is above)"

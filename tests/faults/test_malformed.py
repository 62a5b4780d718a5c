"""Defects 8, 10 and 11: numeric extremes and malformed files, reader by reader. Integers beyond float range,
numbers that overflow, deep nesting, duplicate keys, stray frame numbers that would size gigabytes, malformed
tables, singular or scaled camera matrices and files cut short are each one line naming the file, exit 1 for
data and 2 for calibration and config files, with nothing written."""

from __future__ import annotations

import functools
import json
import re

import h5py
import numpy as np
import pytest
from fault_world import attack

BIG = "1" + "0" * 400                 # 10**400: parses as a Python int, overflows every float


def _sub(path, pattern, repl, count=1):
    text = path.read_text()
    new = re.sub(pattern, repl, text, count=count)
    assert new != text, pattern
    path.write_text(new)


def _json(path, change):
    doc = json.loads(path.read_text())
    change(doc)
    path.write_text(json.dumps(doc))


# --- annotation files: match T.h5 A.json -------------------------------------------------------------------
def _first_click(value):
    return lambda w: _sub(w / "A.json", r"\[\s*[0-9.]+,", f"[{value},")


ANNOTATIONS = {
    "click_int_beyond_float": _first_click(BIG),
    "click_float_overflow": _first_click("1e400"),
    "fps_int_beyond_float": lambda w: _sub(w / "A.json", r'"fps": [0-9.]+', f'"fps": {BIG}'),
    "fps_float_overflow": lambda w: _sub(w / "A.json", r'"fps": [0-9.]+', '"fps": 1e400'),
    "image_size_huge": lambda w: _sub(w / "A.json", r"1920\.0", BIG),
    "frame_huge": lambda w: _sub(w / "A.json", r'"frame": 5', f'"frame": {BIG}'),
    "nested_100": lambda w: _sub(w / "A.json", r'"fps": [0-9.]+', '"fps": ' + "[" * 100 + "]" * 100),
    "nested_100000": lambda w: (w / "A.json").write_text("[" * 100000 + "]" * 100000),
    "duplicate_fps": lambda w: _sub(w / "A.json", r'"fps": ([0-9.]+)', r'"fps": \1, "fps": 30.0'),
    "duplicate_joint": lambda w: _sub(w / "A.json", r'"points": \{',
                                      '"points": {"left_hip": [1, 2], "left_hip": [3, 4],'),
    "top_level_list": lambda w: (w / "A.json").write_text("[1, 2, 3]"),
    "empty": lambda w: (w / "A.json").write_text(""),
    "not_utf8": lambda w: (w / "A.json").write_bytes(b"\xff\xfe{\x00}"),
    "truncated": lambda w: (w / "A.json").write_text((w / "A.json").read_text()[:200]),
}


@pytest.fixture
def here(work, monkeypatch):
    monkeypatch.chdir(work)
    return work


OUT = ("r.json", "o.npz", "o.json", ".T.h5.lock")


@pytest.mark.parametrize("case", sorted(ANNOTATIONS))
def test_malformed_annotations(here, case):
    ANNOTATIONS[case](here)
    attack(here, ["match", "T.h5", "A.json", "-o", "r.json"], 1, "A.json", outputs=OUT)


# --- calibration files: triangulate --calibration calib.toml ----------------------------------------------
def _matrix(rows):
    def change(w):
        text = (w / "calib.toml").read_text()
        start = text.index("matrix = [")
        end = text.index("\n]\n", start) + 2
        (w / "calib.toml").write_text(text[:start] + f"matrix = {rows}" + text[end:])
    return change


CALIBRATIONS = {
    "singular_K": _matrix("[[1000.0, 0.0, 960.0], [0.0, 1000.0, 540.0], [0.0, 0.0, 0.0]]"),
    "K22_is_2": _matrix("[[1000.0, 0.0, 960.0], [0.0, 1000.0, 540.0], [0.0, 0.0, 2.0]]"),
    "K_lower_row": _matrix("[[1000.0, 0.0, 960.0], [1000.0, 1000.0, 540.0], [0.0, 0.0, 1.0]]"),
    "K_last_row_shifted": _matrix("[[1000.0, 0.0, 960.0], [0.0, 1000.0, 540.0], [0.5, 0.0, 1.0]]"),
    "focal_int_beyond_float": _matrix(f"[[{BIG}, 0.0, 960.0], [0.0, 1000.0, 540.0], [0.0, 0.0, 1.0]]"),
    "focal_inf": _matrix("[[inf, 0.0, 960.0], [0.0, 1000.0, 540.0], [0.0, 0.0, 1.0]]"),
    "focal_nan": _matrix("[[nan, 0.0, 960.0], [0.0, 1000.0, 540.0], [0.0, 0.0, 1.0]]"),
    "focal_negative": _matrix("[[-1000.0, 0.0, 960.0], [0.0, 1000.0, 540.0], [0.0, 0.0, 1.0]]"),
    "matrix_nested_200": _matrix("[" * 200 + "1.0" + "]" * 200),
    "matrix_nested_50000": _matrix("[" * 50000 + "1.0" + "]" * 50000),
    "translation_beyond_64_bits": lambda w: _sub(w / "calib.toml", r"translation = \[", f"translation = [{BIG}, "),
    "duplicate_table": lambda w: (w / "calib.toml").write_text((w / "calib.toml").read_text()
                                                               + '\n[cam_0]\nname = "x"\n'),
    "empty": lambda w: (w / "calib.toml").write_text(""),
    "binary": lambda w: (w / "calib.toml").write_bytes(bytes(range(256))),
}


@pytest.mark.parametrize("case", sorted(CALIBRATIONS))
def test_malformed_calibrations_exit_2(here, case):
    CALIBRATIONS[case](here)
    attack(here, ["triangulate", "--calibration", "calib.toml", "--keypoints", "k.npz", "-o", "o.npz"], 2,
           "calib.toml", outputs=OUT)


# --- per-camera keypoint files: the second camera's file is broken ---------------------------------------
def _csv_rows(w, name="cam_1.csv"):
    return (w / name).read_text().splitlines()


def _csv_frame(value, row=3):
    def change(w):
        rows = _csv_rows(w)
        cells = rows[row].split(",")
        rows[row] = ",".join([value] + cells[1:])
        (w / "cam_1.csv").write_text("\n".join(rows) + "\n")
    return change


def _csv_edit(fn):
    def change(w):
        (w / "cam_1.csv").write_text(fn(_csv_rows(w)))
    return change


PLAIN = {
    "frame_1e20": _csv_frame("1e20"),
    "frame_3000000": _csv_frame("3000000", row=-1),
    "frame_1e9": _csv_frame("1000000000", row=-1),
    "frame_beyond_float": _csv_frame(BIG, row=-1),
    "frame_negative": _csv_frame("-1", row=1),
    "frame_fraction": _csv_frame("1.5", row=2),
    "frame_nan": _csv_frame("nan"),
    "frame_repeated": _csv_frame("1", row=3),
    "ragged_row": _csv_edit(lambda r: "\n".join(r[:5] + [r[5] + ",1.0"] + r[6:]) + "\n"),
    "non_numeric": _csv_edit(lambda r: "\n".join(r[:5] + [r[5].replace(".", "x", 1)] + r[6:]) + "\n"),
    "cut_mid_row": _csv_edit(lambda r: "\n".join(r)[:-40]),
    "no_frame_column": _csv_edit(lambda r: "\n".join(["time" + r[0][5:]] + r[1:]) + "\n"),
}


def _coco(change):
    def fn(w):
        _json(w / "cam_1.json", change)
    return fn


def _coco_text(pattern, repl):
    return lambda w: _sub(w / "cam_1.json", pattern, repl)


COCO = {
    "image_id_beyond_float": _coco_text(r'"image_id": 3,', f'"image_id": {BIG},'),
    "image_id_3000000": _coco_text(r'"image_id": 29,', '"image_id": 3000000,'),
    "image_id_negative": _coco_text(r'"image_id": 3,', '"image_id": -4,'),
    "image_id_long_digits": _coco_text(r'"image_id": 3,', '"image_id": "frame_99999999999999999999",'),
    "keypoint_beyond_float": _coco_text(r'"keypoints": \[[0-9.]+', f'"keypoints": [{BIG}'),
    "keypoints_too_few": _coco(lambda d: d[2].update(keypoints=d[2]["keypoints"][:-3])),
    "keypoints_text": _coco(lambda d: d[2].update(keypoints=["a"] * len(d[2]["keypoints"]))),
    "nested_deep": lambda w: (w / "cam_1.json").write_text("[" * 5000 + "]" * 5000),
    "duplicate_key": _coco_text(r'"image_id": 3,', '"image_id": 3, "image_id": 4,'),
    "top_level_number": lambda w: (w / "cam_1.json").write_text("42"),
    "entry_not_object": _coco(lambda d: d.__setitem__(2, [1, 2, 3])),
    "truncated": lambda w: (w / "cam_1.json").write_text((w / "cam_1.json").read_text()[:1000]),
}


def _op_file(w, f=3):
    return w / "op_cam_1" / f"cam_1_{f:012d}_keypoints.json"


OPENPOSE = {
    "frame_3000000": lambda w: _op_file(w).rename(w / "op_cam_1" / "cam_1_000003000000_keypoints.json"),
    "frame_digits_30": lambda w: _op_file(w).rename(w / "op_cam_1" / f"cam_1_{'9' * 30}_keypoints.json"),
    "keypoint_beyond_float": lambda w: _sub(_op_file(w), r'"pose_keypoints_2d": \[[0-9.]+',
                                            f'"pose_keypoints_2d": [{BIG}'),
    "nested_deep": lambda w: _op_file(w).write_text('{"people": ' + "[" * 5000 + "]" * 5000 + "}"),
    "duplicate_people": lambda w: _sub(_op_file(w), r'\{"version"', '{"people": [], "version"'),
    "truncated": lambda w: _op_file(w).write_text(_op_file(w).read_text()[:50]),
    "people_not_list": lambda w: _op_file(w).write_text('{"people": {"a": 1}}'),
    "keypoints_wrong_length": lambda w: _op_file(w).write_text('{"people": [{"pose_keypoints_2d": [1, 2, 3, 4]}]}'),
}


def _dlc_rows(w):
    return (w / "cam_1_dlc.csv").read_text().splitlines()


def _dlc(fn):
    def change(w):
        (w / "cam_1_dlc.csv").write_text(fn(_dlc_rows(w)))
    return change


def _dlc_h5(fill):
    def change(w):
        with h5py.File(w / "cam_1_dlc.h5", "w") as h5:
            fill(h5)
    return change


class _Evil:
    def __reduce__(self):
        return (print, ("pwned",))


def _pickled_class(h5):
    import pickle

    table = h5.create_group("df").create_dataset("table", data=np.zeros(3, dtype=[("index", "i8"),
                                                                                  ("values_block_0", "f8", (3,))]))
    table.attrs["non_index_axes"] = np.void(pickle.dumps([(1, [_Evil()])]))


DLC = {
    "no_coords_row": _dlc(lambda r: "\n".join(r[:2] + r[3:]) + "\n"),
    "header_widths_differ": _dlc(lambda r: "\n".join([r[0] + ",extra"] + r[1:]) + "\n"),
    "non_numeric": _dlc(lambda r: "\n".join(r[:6] + [r[6].split(",", 1)[0] + ",x" + r[6].split(",", 2)[2]]
                                            + r[7:]) + "\n"),
    "ragged_row": _dlc(lambda r: "\n".join(r[:6] + [r[6] + ",3"] + r[7:]) + "\n"),
    "frame_3000000": _dlc(lambda r: "\n".join(r[:-1] + ["img3000000.png" + r[-1][r[-1].index(","):]]) + "\n"),
    "header_only": _dlc(lambda r: "\n".join(r[:1]) + "\n"),
    "h5_no_dataframe": _dlc_h5(lambda h5: h5.create_dataset("x", data=np.zeros(3))),
    "h5_fixed_without_labels": _dlc_h5(lambda h5: h5.create_group("df").attrs.update(axis0_nlevels=3) or
                                       h5["df"].create_dataset("block0_values", data=np.zeros((3, 3)))),
    "h5_pickled_class": _dlc_h5(_pickled_class),
    "h5_not_hdf5": lambda w: (w / "cam_1_dlc.h5").write_text("scorer,bodyparts\n"),
}

READERS = {"plain": (PLAIN, "cam_{}.csv"), "coco": (COCO, "cam_{}.json"), "openpose": (OPENPOSE, "op_cam_{}"),
           "deeplabcut": (DLC, "cam_{}_dlc.csv")}
KEYPOINT_CASES = [(reader, case) for reader, (cases, _) in READERS.items() for case in sorted(cases)]


@pytest.fixture
def here_keypoints(work_keypoints, monkeypatch):
    monkeypatch.chdir(work_keypoints)
    return work_keypoints


@pytest.mark.parametrize("reader, case", KEYPOINT_CASES)
def test_malformed_keypoint_files(here_keypoints, reader, case):
    here = here_keypoints
    cases, pattern = READERS[reader]
    cases[case](here)
    sources = [pattern.format(c) for c in range(3)]
    if case.startswith("h5_"):
        sources[1] = "cam_1_dlc.h5"
    proc = attack(here, ["triangulate", "--calibration", "calib.toml", "--keypoints", *sources, "-o", "o.npz"], 1,
                  sources[1].split("/")[0], outputs=OUT)
    assert "pwned" not in proc.stdout


# --- motion files, run configs, joint maps, offsets ---------------------------------------------------------
def _trc(fn):
    def change(w):
        (w / "m.trc").write_text(fn((w / "m.trc").read_text()))
    return change


TRC = {
    "cut_mid_row": _trc(lambda t: t.rstrip("\n")[:-25]),
    "fewer_rows_than_stated": _trc(lambda t: "\n".join(t.splitlines()[:-5]) + "\n"),
    "marker_count_mismatch": _trc(lambda t: t.replace("\t30\t17\tm", "\t30\t18\tm", 1)),
    "non_numeric": _trc(lambda t: "\n".join(ln if k != 8 else "\t".join(ln.split("\t")[:3] + ["zero"] +
                                                                          ln.split("\t")[4:])
                                            for k, ln in enumerate(t.splitlines())) + "\n"),
    "rate_text": _trc(lambda t: t.replace("60\t60\t30", "fast\t60\t30", 1)),
    "unknown_units": _trc(lambda t: t.replace("\t30\t17\tm", "\t30\t17\tfurlong", 1)),
    "no_header": _trc(lambda t: t.split("\n", 1)[1]),
    "empty": _trc(lambda t: ""),
}


@pytest.mark.parametrize("case", sorted(TRC))
def test_malformed_trc(here, case):
    TRC[case](here)
    attack(here, ["teach", "add", "T.h5", "m.trc"], 1, "m.trc", outputs=OUT)


CONFIGS = {
    "nested_deep": "[match]\nparts = " + "[" * 3000 + "]" * 3000 + "\n",
    "nested_100": "[match]\nparts = " + "[" * 100 + "]" * 100 + "\n",
    "int_beyond_64_bits": f"[match]\nparts = {BIG}\n",
    "duplicate_key": "[match]\nparts = 8\nparts = 4\n",
    "unknown_key": "[match]\nprats = 8\n",
    "not_toml": "this is not = = toml\n",
}


@pytest.mark.parametrize("case", sorted(CONFIGS))
def test_malformed_run_configs_exit_2(here, case):
    (here / "bad.toml").write_text(CONFIGS[case])
    attack(here, ["match", "T.h5", "A.json", "-o", "r.json", "--config", "bad.toml"], 2, "bad.toml", outputs=OUT)


@pytest.mark.parametrize("case", ("nested_deep", "int_beyond_64_bits", "not_toml"))
def test_malformed_joint_maps_exit_2(here, case):
    (here / "bad.toml").write_text(CONFIGS[case].replace("[match]\nparts", "up"))
    attack(here, ["teach", "add", "T.h5", "m.trc", "--joint-map", "bad.toml"], 2, "bad.toml", outputs=OUT)


OFFSETS = {"nested_deep": "[" * 5000 + "]" * 5000, "duplicate_key": '{"reference": "a", "reference": "b"}',
           "int_beyond_float": f'{{"reference": "cam_0", "cameras": [{{"offset_frames": {BIG}}}]}}',
           "list": "[1, 2]", "not_json": "{"}


@pytest.mark.parametrize("case", sorted(OFFSETS))
def test_malformed_offsets(here, case):
    (here / "offsets.json").write_text(OFFSETS[case])
    attack(here, ["triangulate", "--calibration", "calib.toml", "--keypoints", "k.npz", "-o", "o.npz", "--offsets",
                  "offsets.json"], 1, "offsets.json", outputs=OUT)


# --- stamp files: out_dir/.stamps/<step>.json (mitori's own, but in the user's folder) ----------------------
STAMPS = {"list": "[1, 2]", "string": '"up to date"', "number": "3", "null": "null", "empty": "",
          "truncated": '{"step": "s", "config": "ab', "not_json": "not json", "nested_deep": "[" * 5000 + "]" * 5000,
          "not_utf8": b"\xff\xfe{\x00}"}


@pytest.mark.parametrize("case", sorted(STAMPS))
def test_malformed_stamp_reruns_the_step(tmp_path, caplog, case):
    """A stamp that is not a JSON object is no stamp: the step reruns with a warning naming the file (a JSON
    list used to raise AttributeError, an internal error, from ``stamp.get``)."""
    from mitori.runner import Step, execute, stamp_path
    from teaching.config import TeachConfig

    out = tmp_path / "out.txt"
    step = Step("teach", "teach", TeachConfig(), (), (out,), functools.partial(out.write_text, "done"))
    stamps = tmp_path / ".stamps"
    assert execute([step], stamps)[0].run                         # first run: stamped
    assert not execute([step], stamps)[0].run                     # up to date
    stamp = stamp_path(step, stamps)
    text = STAMPS[case]
    stamp.write_bytes(text if isinstance(text, bytes) else text.encode())
    out.write_text("stale")
    with caplog.at_level("WARNING", logger="mitori.runner"):
        decision = execute([step], stamps)[0]
    assert decision.run and decision.reason == "its stamp is unreadable"
    assert out.read_text() == "done" and json.loads(stamp.read_text())["step"] == "teach"   # rerun, stamped anew
    assert any(str(stamp) in r.getMessage() for r in caplog.records), caplog.text

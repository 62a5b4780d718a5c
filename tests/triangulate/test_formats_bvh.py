"""BVH import: forward kinematics against an independent composition, skeleton namings, units and up axis, real
excerpts (tests/data/mocap, licences there), and one clear error per malformed file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from base.errors import InputError
from base.joints import LIMB_JOINTS
from triangulate.formats_bvh import parse_bvh, read_bvh_points
from triangulate.formats_import import import_motion

DATA = Path(__file__).resolve().parents[1] / "data" / "mocap"

# A LAFAN1/Mixamo-named body, centimetres, y up, standing along +y in its rest pose:
# (name, parent, offset cm, channels). LeftShoulder is the clavicle (a LeftArm follows it).
_ROT = ("Zrotation", "Xrotation", "Yrotation")
SKELETON = [
    ("Hips", None, (0, 95, 0), ("Xposition", "Yposition", "Zposition") + _ROT),
    ("LeftUpLeg", "Hips", (10, -5, 0), _ROT), ("LeftLeg", "LeftUpLeg", (0, -44, 0), _ROT),
    ("LeftFoot", "LeftLeg", (0, -42, 0), ("Xrotation", "Yrotation", "Zrotation")),
    ("RightUpLeg", "Hips", (-10, -5, 0), _ROT), ("RightLeg", "RightUpLeg", (0, -44, 0), _ROT),
    ("RightFoot", "RightLeg", (0, -42, 0), ("Yrotation", "Zrotation", "Xrotation")),
    ("Spine", "Hips", (0, 10, 0), _ROT), ("Neck", "Spine", (0, 45, 0), _ROT), ("Head", "Neck", (0, 10, 2), _ROT),
    ("LeftShoulder", "Spine", (3, 40, 0), _ROT), ("LeftArm", "LeftShoulder", (15, 0, 0), _ROT),
    ("LeftForeArm", "LeftArm", (28, 0, 0), _ROT), ("LeftHand", "LeftForeArm", (25, 0, 0), _ROT),
    ("RightShoulder", "Spine", (-3, 40, 0), _ROT), ("RightArm", "RightShoulder", (-15, 0, 0), _ROT),
    ("RightForeArm", "RightArm", (-28, 0, 0), ("Xposition", "Yposition", "Zposition") + _ROT),
    ("RightHand", "RightForeArm", (-25, 0, 0), _ROT),
]
ENDS = {"LeftFoot": (0, -5, 12), "RightFoot": (0, -5, 12), "Head": (0, 12, 0), "LeftHand": (8, 0, 0),
        "RightHand": (-8, 0, 0)}


def _axis_rotation(axis: str, deg: np.ndarray) -> np.ndarray:
    """``(F, 3, 3)`` rotation about a coordinate axis, written out (not scipy, which the reader uses)."""
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    one, zero = np.ones_like(c), np.zeros_like(c)
    rows = {"X": [[one, zero, zero], [zero, c, -s], [zero, s, c]],
            "Y": [[c, zero, s], [zero, one, zero], [-s, zero, c]],
            "Z": [[c, -s, zero], [s, c, zero], [zero, zero, one]]}[axis]
    return np.moveaxis(np.array(rows), (0, 1), (-2, -1))


def _values(rng, frames: int) -> dict[str, np.ndarray]:
    """Channel values per joint, ``(F, n)``: positions in cm near the offsets, rotations within +-60 degrees."""
    out = {}
    for name, _, offset, channels in SKELETON:
        v = rng.uniform(-60, 60, (frames, len(channels)))
        for i, c in enumerate(channels):
            if c.endswith("position"):
                v[:, i] = offset["XYZ".index(c[0])] + rng.uniform(-3, 3, frames)
        out[name] = v
    return out


def _expected(values: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """World positions (cm, file axes) by composing each joint's rotations in channel order."""
    frames = len(next(iter(values.values())))
    pos, rot = {}, {}
    for name, parent, offset, channels in SKELETON:
        v = values[name]
        t = np.tile(np.array(offset, float), (frames, 1))
        r = np.tile(np.eye(3), (frames, 1, 1))
        for i, c in enumerate(channels):
            if c.endswith("position"):
                t[:, "XYZ".index(c[0])] = v[:, i]
            else:
                r = r @ _axis_rotation(c[0], v[:, i])
        if parent is None:
            pos[name], rot[name] = t, r
        else:
            pos[name] = pos[parent] + np.einsum("fab,fb->fa", rot[parent], t)
            rot[name] = rot[parent] @ r
    for name, offset in ENDS.items():
        pos[f"{name}_end"] = pos[name] + rot[name] @ np.array(offset, float)
    return pos


def _bvh_text(values: dict[str, np.ndarray], frame_time: str = "0.0083333", scale: float = 1.0) -> str:
    """The BVH file of ``values``; lengths (offsets, position channels) multiplied by ``scale``."""
    children = {}
    for name, parent, _, _ in SKELETON:
        children.setdefault(parent, []).append(name)
    spec = {name: (offset, channels) for name, _, offset, channels in SKELETON}

    def block(name, depth):
        pad = "  " * depth
        offset, channels = spec[name]
        head = f"{pad}{'ROOT' if depth == 0 else 'JOINT'} {name}\n{pad}{{\n"
        head += f"{pad}  OFFSET {' '.join(repr(o * scale) for o in offset)}\n{pad}  CHANNELS {len(channels)} "
        head += " ".join(channels) + "\n"
        for child in children.get(name, []):
            head += block(child, depth + 1)
        if name in ENDS:
            end = " ".join(repr(o * scale) for o in ENDS[name])
            head += f"{pad}  End Site\n{pad}  {{\n{pad}    OFFSET {end}\n{pad}  }}\n"
        return head + f"{pad}}}\n"

    frames = len(values["Hips"])
    lengths = {name: np.array([scale if c.endswith("position") else 1.0 for c in channels])
               for name, _, _, channels in SKELETON}
    rows = [" ".join(repr(float(x)) for name, *_ in SKELETON for x in values[name][f] * lengths[name])
            for f in range(frames)]
    return ("HIERARCHY\n" + block("Hips", 0) + f"MOTION\nFrames: {frames}\nFrame Time: {frame_time}\n"
            + "\n".join(rows) + "\n")


def test_forward_kinematics_round_trip(tmp_path, rng):
    values = _values(rng, 25)
    path = tmp_path / "take.bvh"
    path.write_text(_bvh_text(values))
    points, naming = read_bvh_points(path)
    expected = _expected(values)
    assert points.fps == 120.0                                 # 1 / 0.0083333, to its written precision
    for i, name in enumerate(points.joint_names):               # exact up to float rounding (measured ~1e-13 cm)
        np.testing.assert_allclose(points.xyz[:, i], expected[name], atol=1e-9, err_msg=name)
    assert naming["left_shoulder"] == "LeftArm" and naming["left_clavicle"] == "LeftShoulder"
    assert naming["left_wrist"] == "LeftHand" and naming["head_top"] == "Head_end" and naming["pelvis"] == "Hips"


def test_import_detects_centimetres_and_y_up(tmp_path, rng):
    values = _values(rng, 10)
    for name, *_ in SKELETON:                                   # a standing body: small joint rotations
        values[name][:, -3:] *= 0.1
    path = tmp_path / "stand.bvh"
    path.write_text(_bvh_text(values))
    motion, report = import_motion(path)
    assert (report["units"], report["units_from"], report["up"], report["up_from"]) == ("cm", "detected", "y",
                                                                                       "detected")
    assert set(LIMB_JOINTS) <= set(motion.joint_names) and "left_clavicle" in motion.joint_names
    expected = _expected(values)
    # y up -> z up: (x, y, z) -> (x, -z, y), centimetres -> metres
    want = np.stack([expected["LeftHand"][:, 0], -expected["LeftHand"][:, 2], expected["LeftHand"][:, 1]], -1) / 100
    np.testing.assert_allclose(motion.joint("left_wrist"), want, atol=1e-11)
    assert np.all(motion.joint("neck")[:, 2] > motion.joint("left_ankle")[:, 2])


def _standing(rng, frames: int) -> dict[str, np.ndarray]:
    values = _values(rng, frames)
    for name, *_ in SKELETON:                                   # small joint rotations: a body standing up
        values[name][:, -3:] *= 0.1
    return values


def test_ambiguous_units_are_required_and_given_units_apply(tmp_path, rng, caplog):
    values = _standing(rng, 5)
    path = tmp_path / "cmu.bvh"
    scale = 0.01 / 0.056444                                     # CMU's unit, 1/0.45 inch: the body measures ~22
    path.write_text(_bvh_text(values, scale=scale))
    with pytest.raises(InputError, match=r"cmu.bvh: cannot tell the units: .* in none of m, cm, mm; give them"):
        import_motion(path)
    motion, report = import_motion(path, units=0.056444)
    assert report["units_from"] == "given"
    with caplog.at_level("WARNING", logger="triangulate.formats_import"):
        import_motion(path, units="m")                        # given wrongly: said, not silently used
    assert "the body measures 24.9 m from shoulders to ankles" in caplog.text       # 1.40 m in CMU units
    centimetres, _ = import_motion(_write(tmp_path / "cm.bvh", _bvh_text(values)))
    np.testing.assert_allclose(motion.xyz, centimetres.xyz, atol=1e-12)


def test_lying_body_needs_the_up_axis(tmp_path, rng):
    values = _standing(rng, 6)
    values["Hips"][:, 4] = 90.0                                 # rotated 90 degrees about x: lying along z
    path = _write(tmp_path / "lying.bvh", _bvh_text(values))
    motion, report = import_motion(path)                        # lying along the file's z: detected
    assert report["up"] in ("z", "-z")
    values["Hips"][:3, 4] = 0.0                                 # half the clip standing, half lying: no axis holds
    with pytest.raises(InputError, match="cannot tell the up axis: .*give it \\(--up"):
        import_motion(_write(tmp_path / "half.bvh", _bvh_text(values)))
    motion, report = import_motion(tmp_path / "half.bvh", up="y")
    assert report["up_from"] == "given"


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


@pytest.mark.parametrize("edit, needle", [
    (lambda t: "", "empty file"),
    (lambda t: t.replace("HIERARCHY", "HIERARCHX"), "line 1: not a BVH file"),
    (lambda t: t[: t.index("MOTION")], "truncated BVH file: expected MOTION"),
    (lambda t: t.rsplit("\n", 3)[0] + "\n", "truncated BVH file: the header promises 4 frames, 2 are there"),
    (lambda t: t.replace("Frame Time: 0.0083333", "Frame Time: 0"), "Frame Time"),
    (lambda t: t.replace("OFFSET 0.0 95.0 0.0", "OFFSET 0.0 95.0"), "OFFSET needs 3 numbers, found 2"),
    (lambda t: t.replace("CHANNELS 6", "CHANNELS 5", 1), "CHANNELS must give a count"),
    (lambda t: t.rstrip("\n") + " 1.0\n", "a frame needs 60 channel values"),
    (lambda t: t.rstrip("\n").rsplit(" ", 1)[0] + " nan\n", "non-finite"),
    (lambda t: t.rstrip("\n").rsplit(" ", 1)[0] + " abc\n", "line 118: a frame has a non-numeric value 'abc'"),
])
def test_malformed_files_name_the_problem(tmp_path, rng, edit, needle):
    text = _bvh_text(_standing(rng, 4))
    path = _write(tmp_path / "bad.bvh", edit(text))
    with pytest.raises(InputError) as info:
        parse_bvh(path)
    assert str(info.value).startswith(str(path)) and needle in str(info.value), str(info.value)
    with pytest.raises(FileNotFoundError):
        parse_bvh(tmp_path / "none.bvh")


def test_real_excerpts_match_an_independent_reader():
    """Positions cross-checked with pybvh 0.9.0 (frame 7, cm), and each skeleton's naming."""
    mocapbank, naming = read_bvh_points(DATA / "mocapbank_30.bvh")
    assert naming["left_shoulder"] == "LeftShoulder" and naming["left_clavicle"] == "LeftCollar"   # Biovision
    np.testing.assert_allclose(mocapbank.joint("LeftWrist")[7], [-37.576, 93.7063, 248.7768], atol=1e-4)
    np.testing.assert_allclose(mocapbank.joint("RightAnkle")[7], [-45.4495, 10.7188, 228.5971], atol=1e-4)
    mixamo, naming = read_bvh_points(DATA / "mixamo_10.bvh")
    assert naming["left_wrist"] == "mixamorig:LeftHand" and naming["head_top"] == "mixamorig:HeadTop_End"
    np.testing.assert_allclose(mixamo.joint("mixamorig:LeftHand")[7], [29.3493, 83.8322, 10.9626], atol=1e-4)
    np.testing.assert_allclose(mixamo.joint("mixamorig:RightFoot")[7], [-4.8486, 11.5049, 0.6127], atol=1e-4)


@pytest.mark.parametrize("clip", ["mocapbank_30.bvh", "mixamo_10.bvh"])
def test_real_excerpts_import_as_a_person(clip):
    motion, report = import_motion(DATA / clip)
    assert (report["units"], report["up"]) == ("cm", "y") and motion.fps == 30.0
    assert set(LIMB_JOINTS) <= set(motion.joint_names)
    height = motion.xyz[..., 2].max(1) - motion.xyz[..., 2].min(1)
    assert np.all((1.3 < height) & (height < 1.9)), height       # measured: 1.58-1.76 m
    thigh = np.linalg.norm(motion.joint("left_hip") - motion.joint("left_knee"), axis=-1)
    np.testing.assert_allclose(thigh, thigh[0], rtol=1e-9)       # a rigid skeleton: bones keep their length

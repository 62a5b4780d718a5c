"""Board-detection files: round trip (including failed views) and damaged files."""

from __future__ import annotations

import numpy as np
import pytest

from base.errors import InputError
from capture.calibration.board_detections import load_detections, save_detections
from capture.calibration.boards import BoardDetection


def _views(rng):
    return [BoardDetection(rng.permutation(40)[:n], rng.uniform(0, 1000, (n, 2)), (1920, 1080))
            for n in (12, 0, 30)] + [BoardDetection.failed((1920, 1080), "no markers found")]


def test_round_trip(tmp_path, rng):
    views = _views(rng)
    save_detections(views, [f"view_{i}.png" for i in range(4)], tmp_path / "cam_0.npz")
    back = load_detections(tmp_path / "cam_0.npz")
    assert [bool(d) for d in back] == [bool(d) for d in views] == [True, False, True, False]
    for a, b in zip(back, views):
        np.testing.assert_array_equal(a.ids, b.ids)
        np.testing.assert_array_equal(a.xy, b.xy)
        assert a.image_wh == b.image_wh and a.reason == b.reason


def test_damaged_files(tmp_path, rng):
    path = tmp_path / "cam_0.npz"
    save_detections(_views(rng), ["a", "b", "c", "d"], path)
    data = dict(np.load(path))
    data["counts"] = data["counts"] + 1
    np.savez(tmp_path / "bad.npz", **data)
    with pytest.raises(InputError, match="bad.npz: board detections are inconsistent"):
        load_detections(tmp_path / "bad.npz")
    (tmp_path / "cut.npz").write_bytes(path.read_bytes()[:100])
    with pytest.raises(InputError, match="cut.npz: not a readable .npz archive"):
        load_detections(tmp_path / "cut.npz")

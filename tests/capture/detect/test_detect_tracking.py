"""Person slots over time: the largest person first, identities kept when the backend's order changes."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from fake_pose import JOINTS, ScriptedBackend, person

from capture.detect.backend import People
from capture.detect.tracking import merge_duplicates, track_people

IMAGE = np.zeros((10, 10, 3), np.uint8)


def frames(n):
    return [(k, IMAGE) for k in range(n)]


def centre_of(xy):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)          # empty slots are all-NaN
        return np.nanmean(xy, axis=-2)


def test_the_largest_person_is_taken():
    large = person((300, 300), size=200)
    backend = ScriptedBackend([[person((50, 50), size=60), large]] * 3)
    tracks = track_people(frames(3), backend, people=1)
    np.testing.assert_array_equal(tracks.xy[:, 0], np.repeat(large.xy, 3, axis=0))


def test_slots_keep_their_person_whatever_the_order():
    a = [person((100 + 5 * k, 100), size=80) for k in range(6)]
    b = [person((400 - 5 * k, 120), size=90) for k in range(6)]
    script = [[a[k], b[k]] if k % 2 else [b[k], a[k]] for k in range(6)]
    tracks = track_people(frames(6), ScriptedBackend(script), people=2)
    x = centre_of(tracks.xy)[..., 0]                                  # (F, P)
    slot_b = int(np.argmax(x[0]))                                     # b is larger: it took slot 0
    assert slot_b == 0
    np.testing.assert_allclose(x[:, 0], [400 - 5 * k for k in range(6)])
    np.testing.assert_allclose(x[:, 1], [100 + 5 * k for k in range(6)])


def test_the_previous_frames_people_are_handed_back():
    backend = ScriptedBackend([[person((100, 100))], [person((102, 100))], [], [person((104, 100))]])
    track_people(frames(4), backend, people=1, times_s=[0.5, 0.75, 1.0, 1.25])
    assert backend.times == [0.5, 0.75, 1.0, 1.25]
    assert backend.tracked[0] is None
    assert backend.tracked[1].roi[0, 0] == 100 and backend.tracked[2].roi[0, 0] == 102
    assert backend.tracked[3] is None                                 # lost in frame 2


def test_a_lost_person_leaves_a_gap():
    backend = ScriptedBackend([[person((100, 100))], [], [], [person((101, 100))]])
    tracks = track_people(frames(4), backend, people=1)
    assert np.isnan(tracks.xy[1:3]).all() and (tracks.score[1:3] == 0).all() and (tracks.person_score[1:3] == 0).all()
    assert np.isfinite(tracks.xy[[0, 3]]).all()


def test_someone_else_goes_to_the_free_slot():
    """Slot 0's person is lost while a stranger appears far away: the stranger takes the never-used slot 1."""
    near, far = person((100, 100)), person((600, 600))
    script = [[near], [near], [far], [near, far]]
    tracks = track_people(frames(4), ScriptedBackend(script), people=2)
    x = centre_of(tracks.xy)[..., 0]
    np.testing.assert_allclose(x[:, 0], [100, 100, np.nan, 100])
    np.testing.assert_allclose(x[:, 1], [np.nan, np.nan, 600, 600])


def test_a_person_found_twice_is_kept_once():
    found = [person((100, 100), score=0.8), person((102, 101), score=0.9), person((400, 100))]
    twice = People.stack(found, len(JOINTS))
    merged = merge_duplicates(twice)
    assert len(merged) == 2
    assert merged.person_score.tolist() == [0.9, 0.9]


def test_no_frames():
    tracks = track_people([], ScriptedBackend([]), people=2)
    assert tracks.xy.shape == (0, 2, len(JOINTS), 2)


@pytest.mark.parametrize("bad", ["xy", "person_score", "roi", "state"])
def test_people_of_the_wrong_shape_are_refused(bad):
    arrays = dict(xy=np.zeros((2, 5, 2)), score=np.zeros((2, 5)), person_score=np.zeros(2), roi=np.zeros((2, 4)),
                  state=np.zeros((2, 3)))
    arrays[bad] = arrays[bad][:1]
    with pytest.raises(ValueError, match=f"{bad}: expected shape"):
        People(**arrays)

"""OpenPose JSON output: one folder per camera, one ``*_keypoints.json`` file per frame.

Each file is ``{"people": [{"pose_keypoints_2d": [x0, y0, c0, x1, ...]}, ...]}``. Frames are ordered by the
number in the file name, numerically (``..._10_`` after ``..._9_``); frame numbers missing from the folder
become NaN frames. An empty ``people`` list is a frame where nobody was detected; OpenPose writes undetected
keypoints as ``0, 0, 0``, so a confidence of 0 marks a missing keypoint.
"""

from __future__ import annotations

import os
from pathlib import Path

from base.errors import InputError
from base.files import read_document
from capture.keypoints.layouts import KeypointLayout, get_layout
from capture.keypoints.person_detections import Detections, frame_number, json_files, keypoint_rows, pack

_KEY = "pose_keypoints_2d"


def read_openpose(folder: str | os.PathLike, layout: str | KeypointLayout | None = None,
                  joints=None) -> Detections:
    """Read one camera's OpenPose folder.

    Args:
        folder: the camera's folder of ``*.json`` files.
        layout: ``BODY_25``, ``BODY_25B`` or ``COCO_18``; default from the keypoint count (25 -> BODY_25).
        joints: canonical joint names to keep (default: every named joint of the layout).

    Returns:
        :class:`~capture.keypoints.person_detections.Detections` with every person of every frame.

    Raises:
        FileNotFoundError: no such folder.
        InputError: no JSON files, a truncated or malformed file, keypoints of the wrong length (names the
            file and the person).
    """
    folder = Path(folder)
    people: dict[int, list] = {}
    resolved = get_layout(layout) if layout is not None else None
    for path in json_files(folder):
        number = frame_number(path.stem, path)
        if number in people:
            raise InputError(f"frame {number} appears twice (also in another file of {folder})", path)
        rows, resolved = _read_frame(path, resolved)
        people[number] = rows
    if not isinstance(resolved, KeypointLayout):
        raise InputError("no person was detected in any frame, so the keypoint layout is unknown; pass layout=",
                         folder)
    return pack(people, resolved, joints, folder)


def _read_frame(path: Path, layout):
    doc = read_document(path, "keypoint file", "json")
    if not isinstance(doc, dict) or not isinstance(doc.get("people"), list):
        raise InputError("expected an OpenPose object with a 'people' list", path)
    rows = []
    for p, person in enumerate(doc["people"]):
        if not isinstance(person, dict) or _KEY not in person:
            raise InputError(f"person {p}: no {_KEY!r}", path)
        values = person[_KEY]
        if not values:  # OpenPose writes [] for a person found only by the face or hand model
            continue
        row, layout = keypoint_rows(values, layout, f"frame {frame_number(path.stem, path)}, person {p}", path)
        rows.append(row)
    return rows, layout

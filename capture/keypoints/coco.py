"""COCO-style keypoint JSON (COCO-17, HALPE-26): one file per camera.

Two shapes are read: the *results* list that detectors write (``[{"image_id": 12, "keypoints": [x, y, c, ...],
"score": s}, ...]``; AlphaPose writes ``"image_id": "12.jpg"``), and the *dataset* object (``{"images": [...],
"annotations": [...]}``) whose third value per keypoint is the visibility flag (0 = not labelled). The frame
number is the image id, or the number in it (or in the image's ``file_name``). A confidence of 0 marks a
missing keypoint; dataset flags 1 and 2 both count as confidence 1.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from base.errors import InputError
from base.files import read_document
from capture.keypoints.layouts import KeypointLayout, get_layout
from capture.keypoints.person_detections import Detections, frame_number, keypoint_rows, pack


def read_coco(path: str | os.PathLike, layout: str | KeypointLayout | None = None, joints=None) -> Detections:
    """Read one camera's COCO-style keypoint file.

    Args:
        path: the ``.json`` file.
        layout: ``COCO_17`` or ``HALPE_26`` (any known layout); default from the keypoint count.
        joints: canonical joint names to keep (default: every named joint of the layout).

    Raises:
        FileNotFoundError: no such file.
        InputError: not JSON (or truncated), not a list of detections or a dataset object, a detection without
            ``image_id`` or ``keypoints``, keypoints of the wrong length (names the file and the entry).
    """
    path = Path(path)
    doc = read_document(path, "keypoint file", "json")
    dataset = isinstance(doc, dict)
    if dataset:
        if not isinstance(doc.get("annotations"), list):
            raise InputError("expected a list of detections or an object with an 'annotations' list", path)
        names = {im.get("id"): im.get("file_name") for im in doc.get("images", []) if isinstance(im, dict)}
        entries = doc["annotations"]
    elif isinstance(doc, list):
        names, entries = {}, doc
    else:
        raise InputError(f"expected a list of detections, got {type(doc).__name__}", path)
    people: dict[int, list] = {}
    resolved = get_layout(layout) if layout is not None else None
    for k, entry in enumerate(entries):
        if not isinstance(entry, dict) or "image_id" not in entry or "keypoints" not in entry:
            raise InputError(f"entry {k}: expected an object with 'image_id' and 'keypoints'", path)
        image = entry["image_id"]
        number = image if isinstance(image, int) else frame_number(names.get(image) or image, path)
        rows, resolved = keypoint_rows(entry["keypoints"], resolved, f"entry {k} (frame {number})", path)
        if dataset:
            rows = rows.copy()
            rows[:, 2] = np.where(rows[:, 2] > 0, 1.0, 0.0)
        people.setdefault(int(number), []).append(rows)
    if not isinstance(resolved, KeypointLayout):
        raise InputError("the file holds no detections, so the keypoint layout is unknown; pass layout=", path)
    return pack(people, resolved, joints, path)

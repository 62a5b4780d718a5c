"""What the page can ask for, independent of HTTP: the session's state, frames, saving, matching, proposals.

Two modes: ``annotate`` (a clip and an annotation file to edit, optionally a teaching set to match against) and
``view`` (a results file made by ``mitori match``, read-only, with the clip when given).
"""

from __future__ import annotations

import logging
import secrets
import threading
from dataclasses import dataclass, field
from pathlib import Path

from base.errors import InputError
from base.joints import COCO_BONES, LIMB_JOINTS
from match.annotations import load_annotations
from match.config import MatchConfig
from mitori.web.frames import Clip
from mitori.web.proposals import Proposer, parse_request
from mitori.web.store import AnnotationStore

log = logging.getLogger(__name__)

#: The order the page guides the clicks in: each limb from the body outwards, left side first.
CLICK_ORDER = ("left_shoulder", "left_elbow", "left_wrist", "right_shoulder", "right_elbow", "right_wrist",
               "left_hip", "left_knee", "left_ankle", "right_hip", "right_knee", "right_ankle")


def _rows(library) -> dict:
    """Which motion and original frame each score-curve row is (the library's row order)."""
    return {"motions": list(library.motion_names), "motion_index": library.motion_index.tolist(),
            "frame_index": library.frame_index.tolist()}


@dataclass
class WebApp:
    """One launch of the page.

    Attributes:
        mode: ``"annotate"`` or ``"view"``.
        clip: the frames shown (None in view mode without ``--clip``).
        store: the annotation file being edited (annotate mode), else None.
        teaching: the teaching set matched against (None: no match button).
        match_config: the ``[match]`` table used by the match button.
        result: view mode: the results document shown.
        proposer: the 2D detector proposing joints (``--detect``), or None.
        token: the per-launch secret every request must carry.
    """

    mode: str
    clip: Clip | None = None
    store: AnnotationStore | None = None
    teaching: Path | None = None
    match_config: MatchConfig = field(default_factory=MatchConfig)
    result: dict | None = None
    view_annotations: dict | None = None
    library: object = None
    proposer: Proposer | None = None
    token: str = field(default_factory=lambda: secrets.token_urlsafe(24))
    _match_lock: threading.Lock = field(default_factory=threading.Lock)

    def state(self) -> dict:
        """Everything the page needs at load: the clip, the annotation document, joints, bones, mode."""
        clip = None if self.clip is None else {
            "name": self.clip.path.name, "kind": self.clip.kind, "frame_count": self.clip.frame_count,
            "size_wh": list(self.clip.size_wh), "fps": self.clip.fps, "fps_source": self.clip.fps_source}
        limbs = set(LIMB_JOINTS)
        return {
            "mode": self.mode, "clip": clip, "joints": list(CLICK_ORDER),
            "bones": [list(b) for b in COCO_BONES if set(b) <= limbs],
            "annotations": self.store.document() if self.store else self.view_annotations,
            "annotations_path": str(self.store.path) if self.store else None,
            "resumed": bool(self.store and self.store.resumed),
            "teaching": None if self.teaching is None else self.teaching.name,
            "detect": self.proposer is not None, "result": self.result,
            "rows": None if self.library is None else _rows(self.library),
        }

    def frame_jpeg(self, index: int) -> bytes:
        return self.clip.jpeg(self.check_frame(index))

    def save(self, doc) -> dict:
        if self.store is None:
            raise PermissionError("mitori view is read-only")
        return self.store.save(doc)

    def check_frame(self, index: int) -> int:
        """``index`` when the clip has that frame; InputError otherwise (or without a clip)."""
        if self.clip is None:
            raise InputError("no clip was given (mitori view --clip CLIP shows its frames)")
        return self.clip.check_index(index)

    def proposals(self, index: int, request=None) -> dict:
        """The detector's joints in frame ``index`` (:meth:`~mitori.web.proposals.Proposer.propose`), looking
        where the page's ``request`` says (:func:`~mitori.web.proposals.parse_request`)."""
        if self.proposer is None:
            raise PermissionError("started without --detect")
        near, view = parse_request(request)
        return self.proposer.propose(self.clip.image(self.check_frame(index)), near, view)

    def match(self) -> dict:
        """Match the saved annotations against the teaching set: ``{"frames": [result entries], "rows": ...}``."""
        from match.run import match_annotations

        if self.teaching is None or self.store is None:
            raise PermissionError("started without --teaching: nothing to match against")
        notes = self.store.annotations()
        with self._match_lock:
            results = match_annotations(self.match_config, self.teaching, notes, self.library)
        return {"frames": [r.to_entry() for r in results], "rows": _rows(self.library)}


def load_library(teaching: Path):
    """The teaching set's library (read once at launch, so a bad set fails before the page opens)."""
    from teaching.teaching_set import TeachingSet

    with TeachingSet(teaching) as ts:
        return ts.library()


def view_app(result_path: Path, clip: Clip | None) -> WebApp:
    """A read-only app showing the results file ``result_path`` (from ``mitori match``).

    The annotation file and the teaching set it names are read when they still exist (for the clicks and the
    score curve's motion names); without them the page shows the fitted joints and unlabelled curves. A version 1
    file (before ``format_version``) is shown under version 2's names (``docs/match_results.md``).

    Raises:
        FileNotFoundError, InputError: the file is missing, is not a results file, or is of a later format version.
    """
    from base.files import read_document

    doc = read_document(result_path, "results file", "json", InputError)
    frames = _result_frames(doc, result_path)
    base = result_path.parent
    notes = _optional(doc.get("annotations"), base, "annotation file", load_annotations)
    library = _optional(doc.get("teaching_set"), base, "teaching set", load_library)
    annotations = None
    if notes is not None:
        annotations = {"image_size": list(notes.image_wh), "fps": notes.fps, "frames": [
            {"frame": f.clicks.frame, "clip": f.clip,
             "points": {n: list(map(float, xy)) for n, xy in zip(f.clicks.joint_names, f.clicks.xy)}}
            for f in notes.frames]}
    if library is not None and any(len(f.get("scores") or []) != len(library) for f in frames):
        log.warning("the teaching set %s has changed since the match (other row count); curves unlabelled",
                    doc.get("teaching_set"))
        library = None
    return WebApp("view", clip=clip, result={"frames": frames}, view_annotations=annotations, library=library)


#: Version 1 names of a results entry -> version 2's (``docs/match_results.md``).
_V1_NAMES = {"frame": "query_frame", "e": "scores", "e_w": "smoothed_scores"}


def _result_frames(doc, path: Path) -> list[dict]:
    """The ``frames`` entries of a results document, under format version 2's names.

    Raises:
        InputError: not a results document of ``mitori match``, or a format version this page does not know.
    """
    from match.run import RESULTS_FORMAT, RESULTS_VERSION

    if not isinstance(doc, dict):
        raise InputError("not a results file of mitori match (expected a JSON object)", path)
    version = doc.get("format_version", 1) if "format" in doc else 1
    if "format" in doc and doc["format"] != RESULTS_FORMAT:
        raise InputError(f"not a results file of mitori match (format {doc['format']!r})", path)
    if type(version) is not int or not 1 <= version <= RESULTS_VERSION:
        raise InputError(f"results format version {version!r} is newer than this mitori reads "
                         f"(1..{RESULTS_VERSION}): update mitori", path)
    frames = doc.get("frames")
    key = "query_frame" if version >= 2 else "frame"
    if not (isinstance(frames, list) and frames and all(isinstance(f, dict) and key in f for f in frames)):
        raise InputError(f"not a results file of mitori match (expected 'frames': [{{'{key}': ...}}, ...])", path)
    if version >= 2:
        return frames
    log.info("%s is a version 1 results file; read under version 2's names", path)
    return [_upgraded_v1(f) for f in frames]


def _upgraded_v1(entry: dict) -> dict:
    out = {_V1_NAMES.get(k, k): v for k, v in entry.items()}
    if isinstance(out.get("runner_up"), dict):
        out["runner_up"] = {("teaching_frame" if k == "frame" else k): v for k, v in out["runner_up"].items()}
    return out


def _optional(name, base: Path, what: str, read):
    """``read(path)`` of a file a results document names, or None (with a warning) when it is gone."""
    if not isinstance(name, str) or not name:
        return None
    path = Path(name) if Path(name).is_absolute() or Path(name).exists() else base / name
    if not path.exists():
        log.warning("the %s %s named by the results is not there; showing the results without it", what, name)
        return None
    return read(path)

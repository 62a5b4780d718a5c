"""The annotation file the page edits: resumed when it exists, validated by the match stage's own reader, written
atomically on every change, and never written over when someone else changed it on disk.

The file is the match stage's annotation JSON (:mod:`match.annotations`); the page sends the whole document on
every change and this module checks it with :func:`match.annotations.parse_annotations` (the CLI's rules), plus
what only the clip knows: the image size and the frame range.
"""

from __future__ import annotations

import logging
import os
import threading
from pathlib import Path

from base.errors import InputError
from match.annotations import AnnotatedFrame, Annotations, load_annotations, parse_annotations, save_annotations

log = logging.getLogger(__name__)


class ConflictError(InputError):
    """The annotation file changed on disk since this app loaded or wrote it; it is not written over."""


def _stamp(path: Path):
    """What identifies one version of a file: inode, size, modification time (ns); None when absent."""
    try:
        st = path.stat()
    except FileNotFoundError:
        return None
    return st.st_ino, st.st_size, st.st_mtime_ns


def _entry(frame: AnnotatedFrame) -> dict:
    """One frame of :class:`Annotations` as the document's frame entry (the page's form)."""
    c = frame.clicks
    points = {n: [float(x), float(y)] + ([float(w)] if w != 1.0 else [])
              for n, (x, y), w in zip(c.joint_names, c.xy, c.confidence)}
    return {"frame": c.frame, "clip": frame.clip, "points": points}


class AnnotationStore:
    """The annotation file of one ``mitori annotate`` session.

    Args:
        path: the annotation JSON; read and validated when it exists (resume), created on the first save.
        size_wh: the clip's ``(width, height)``, pixels; a resumed file must have the same ``image_size``.
        frame_count: the clip's number of frames; a resumed file's frames must be inside it.
        fps: the clip's frame rate for a new file.
        image_paths: ``frame -> image file`` for a clip of images (written as the frame's ``image``, relative to
            the annotation file's folder), or None for a video.

    Raises:
        InputError: the existing file is invalid or does not fit the clip (nothing is written).
    """

    def __init__(self, path: Path, size_wh: tuple[int, int], frame_count: int, fps: float, image_paths=None):
        self.path = Path(path)
        self.size_wh, self.frame_count, self._image_paths = tuple(size_wh), int(frame_count), image_paths
        self._lock = threading.Lock()
        self.resumed = self.path.exists()
        if self.resumed:
            notes = load_annotations(self.path)
            self._check_fits(notes, self.path)
            self.fps = notes.fps
            self._frames = [_entry(f) for f in notes.frames]
        else:
            self.fps, self._frames = float(fps), []
        self._version = _stamp(self.path)

    def document(self) -> dict:
        """The current annotation document (``frames`` may be empty before the first click)."""
        with self._lock:
            return {"image_size": list(self.size_wh), "fps": self.fps, "frames": [dict(f) for f in self._frames]}

    def annotations(self) -> Annotations:
        """The saved annotations, validated; InputError when no joint is clicked yet."""
        doc = self.document()
        if not doc["frames"]:
            raise InputError("no frame has clicked joints yet", self.path)
        return parse_annotations(doc)

    def _check_fits(self, notes: Annotations, where) -> None:
        if tuple(notes.image_wh) != tuple(map(float, self.size_wh)):
            raise InputError(f"annotations are for a {notes.image_wh[0]:g}x{notes.image_wh[1]:g} image but the clip "
                             f"is {self.size_wh[0]}x{self.size_wh[1]}", where)
        for f in notes.frames:
            if not 0 <= f.clicks.frame < self.frame_count:
                raise InputError(f"frame {f.clicks.frame} is outside the clip (frames 0..{self.frame_count - 1})",
                                 where)

    def _with_images(self, notes: Annotations) -> Annotations:
        if self._image_paths is None:
            return Annotations(notes.image_wh, notes.fps, tuple(AnnotatedFrame(f.clicks, f.clip) for f in notes.frames))
        base = self.path.parent.resolve()
        frames = tuple(AnnotatedFrame(f.clicks, f.clip,
                                      os.path.relpath(self._image_paths(f.clicks.frame).resolve(), base))
                       for f in notes.frames)
        return Annotations(notes.image_wh, notes.fps, frames)

    def save(self, doc) -> dict:
        """Validate the page's document and write it atomically.

        Returns:
            ``{"saved": bool, "frames": n, "message": str}``; nothing is written when no joint is clicked.

        Raises:
            InputError: the document breaks the annotation reader's rules or does not fit the clip.
            ConflictError: the file changed on disk since it was loaded or last written here.
        """
        if isinstance(doc, dict) and doc.get("frames") == []:
            # An empty file would not be a valid annotation file: keep the last saved state.
            return {"saved": False, "frames": 0,
                    "message": "no clicked joints: nothing written (the file keeps its last saved state)"}
        notes = parse_annotations(doc)
        self._check_fits(notes, "annotations")
        with self._lock:
            if _stamp(self.path) != self._version:
                raise ConflictError("changed on disk since mitori annotate loaded it; not written over "
                                    "(restart mitori annotate to load the new version)", self.path)
            save_annotations(self._with_images(notes), self.path)
            self._version = _stamp(self.path)
            self.fps, self._frames = notes.fps, [_entry(f) for f in notes.frames]
        log.info("saved %s (%d frames)", self.path, len(notes.frames))
        return {"saved": True, "frames": len(notes.frames), "message": f"saved {len(notes.frames)} frames"}

"""File helpers shared by every stage: atomic writes, content hashes, reading TOML/JSON documents."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
import tomllib
from pathlib import Path

from base.errors import InputError, os_reason


class AtomicFile:
    """A temporary file beside ``path`` that :meth:`commit` renames over ``path``, or :meth:`abort` deletes.

    The rename is atomic on POSIX, so a reader (or an interrupted run) sees either the old file or the new
    one, never a half-written file; readers that already opened the old file keep reading it undisturbed.
    ``path`` is resolved first (:func:`base.outputs.resolve_output`): a symlink's target is replaced, the link kept.
    """

    def __init__(self, path: str | os.PathLike):
        from base.outputs import resolve_output

        self.path = resolve_output(path)          # through symlinks; refuses devices, folders, hard-linked files
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".tmp", dir=self.path.parent)
        os.close(fd)
        self.tmp = Path(tmp)

    def commit(self) -> None:
        """Move the temporary file over ``path``, keeping the old file's permissions (mkstemp makes 0600)."""
        mode = self.path.stat().st_mode & 0o777 if self.path.exists() else 0o644
        os.chmod(self.tmp, mode)
        os.replace(self.tmp, self.path)

    def abort(self) -> None:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(self.tmp)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike):
    """Yield a temporary path beside ``path``; on success rename it over ``path``, on failure delete it.

    Raises:
        InputError: the write failed in the file system (no space left, the file-size limit), naming ``path``.
    """
    atomic = AtomicFile(path)
    try:
        yield atomic.tmp
        atomic.commit()
    except (OSError, RuntimeError) as exc:  # a full disk, a size limit (h5py raises RuntimeError): name the file
        raise write_failure(exc, atomic.path) from exc
    finally:
        atomic.abort()


def write_failure(exc: BaseException, path: Path) -> BaseException:
    """An InputError naming ``path`` for a failed write (``exc`` itself when it is not a file-system failure)."""
    reason = os_reason(exc)
    return exc if reason is None else InputError(f"could not write it: {reason} (nothing was changed)", path)


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically (UTF-8)."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def file_sha256(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def package_version() -> str:
    """The installed mitori distribution's version (``0+unknown`` when run from a bare checkout)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("mitori")
    except PackageNotFoundError:
        return "0+unknown"


def read_document(path: str | os.PathLike, what: str, fmt: str, error: type | None = None):
    """Parse a TOML or JSON file.

    Args:
        path: the file.
        what: what the file is, for the not-found message (``"calibration file"``).
        fmt: ``"toml"`` or ``"json"``.
        error: the error class for unparsable content (a ``MitoriError`` subclass; default ``InputError``).

    Raises:
        FileNotFoundError: no such file.
        error: not valid UTF-8 TOML/JSON; the message names the file.
    """
    error = error or InputError
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: {what} not found")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"not a valid {fmt.upper()} file ({exc})", path) from None
    return parse_document(text, fmt, path, error)


#: Documents nest at most this deep: deeper ones are refused (a parser's or a reader's recursion would fail).
MAX_DEPTH = 64
#: Integers in documents must fit in 64 bits: a larger one cannot become a float or an array value.
_INT_LIMIT = 2 ** 63


def parse_document(text: str, fmt: str, source, error: type | None = None):
    """Parse TOML or JSON text from ``source`` (named in messages), trusting nothing in it.

    Refused, as ``error`` (default InputError) naming ``source``: invalid syntax, nesting deeper than
    :data:`MAX_DEPTH`, integers beyond 64 bits (``10**400`` parses in Python but overflows every float), JSON
    numbers that overflow to infinity (``1e400``), and duplicate JSON keys (which would silently take the last).
    """
    error = error or InputError
    is_toml = fmt == "toml"
    try:
        doc = tomllib.loads(text) if is_toml else json.loads(
            text, object_pairs_hook=_unique_keys, parse_int=_bounded_int, parse_float=_finite_float)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise error(f"not a valid {'TOML' if is_toml else 'JSON'} file ({exc})", source) from None
    except RecursionError:
        raise error(f"nested too deeply (more than {MAX_DEPTH} levels are refused)", source) from None
    except _Refused as exc:
        raise error(str(exc), source) from None
    problem = _tree_problem(doc)
    if problem:
        raise error(problem, source)
    return doc


class _Refused(ValueError):
    """A value the JSON hooks refuse (turned into the caller's error naming the file)."""


def _unique_keys(pairs):
    doc = {}
    for key, value in pairs:
        if key in doc:
            raise _Refused(f"key {key!r} appears twice in one object (which one is meant?)")
        doc[key] = value
    return doc


def _bounded_int(text: str) -> int:
    if len(text.lstrip("-")) > 19 or abs(int(text)) >= _INT_LIMIT:
        raise _Refused(f"integer {text[:24]}{'...' if len(text) > 24 else ''} is too large (64 bits at most)")
    return int(text)


def _finite_float(text: str) -> float:
    value = float(text)
    if value in (float("inf"), float("-inf")):
        raise _Refused(f"number {text[:24]} is too large for a float")
    return value


def _tree_problem(doc) -> str | None:
    """Too deep, or an integer beyond 64 bits (TOML's), walked without recursion."""
    stack = [(doc, 1)]
    while stack:
        value, depth = stack.pop()
        if depth > MAX_DEPTH:
            return f"nested too deeply (more than {MAX_DEPTH} levels are refused)"
        if isinstance(value, dict):
            stack.extend((v, depth + 1) for v in value.values())
        elif isinstance(value, list):
            stack.extend((v, depth + 1) for v in value)
        elif isinstance(value, int) and not isinstance(value, bool) and abs(value) >= _INT_LIMIT:
            return f"integer {str(value)[:24]}... is too large (64 bits at most)"
    return None


@contextlib.contextmanager
def quiet_fd2():
    """Send file descriptor 2 to /dev/null for the duration (C libraries' direct writes)."""
    saved = os.dup(2)
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)

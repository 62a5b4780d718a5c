"""The one place output paths are resolved and checked before anything is written.

mitori writes every file atomically (a temporary file beside the target, renamed over it; :mod:`base.files`). That
is safe only when the target is an ordinary file reached by one name, and never one of the command's inputs:

- an output that is an input (the same resolved path, or the same inode: a hard link, a symlink, ``./x`` and
  ``x``) would destroy the input the command is still reading: refused before any work;
- a symlink is followed: the real file is replaced and the link stays (a dangling link is refused, since its
  target is not where the user looked);
- a file with several hard links is refused: the rename would give this name a new file and leave the old
  contents under the other names, splitting what the user thinks is one file;
- an existing output that is not a regular file (a directory, ``/dev/full``, a FIFO, a socket) is refused: the
  rename would replace the device node or fail half-way.

Every refusal is a :class:`~base.errors.ConfigError` (exit 2) naming the path and the reason.
"""

from __future__ import annotations

import errno
import os
import stat
from collections.abc import Iterable
from pathlib import Path

from base.errors import ConfigError

Pathish = str | os.PathLike


def _identity(path: Path) -> tuple[int, int] | None:
    """``(device, inode)`` of an existing path (symlinks followed), None if it does not exist."""
    try:
        st = os.stat(path)
    except (FileNotFoundError, NotADirectoryError):
        return None
    except OSError as exc:  # a link loop is no input; permission and the rest: say so rather than guess
        if exc.errno == errno.ELOOP:
            return None
        raise ConfigError(f"cannot inspect it ({exc.strerror})", path) from None
    return st.st_dev, st.st_ino


def resolve_output(path: Pathish) -> Path:
    """The file an atomic write to ``path`` must replace: ``path`` with symlinks resolved.

    Raises:
        ConfigError: a dangling symlink or a symlink loop, an existing path that is not a regular file, or a
            regular file with more than one hard link.
    """
    given = Path(path)
    try:
        real = Path(os.path.realpath(given, strict=False))
    except OSError as exc:
        raise ConfigError(f"cannot resolve the output path ({exc.strerror or exc})", given) from None
    if given.is_symlink() and not real.exists():
        raise ConfigError(f"output is a symlink to {real}, which does not exist (or is a link loop); "
                          "give the real path", given)
    try:
        st = os.lstat(real)
    except (FileNotFoundError, NotADirectoryError):   # a new file (or one under a file: mkdir says so)
        return real
    except OSError as exc:
        raise ConfigError(f"cannot inspect the output ({exc.strerror})", given) from None
    if not stat.S_ISREG(st.st_mode):
        kind = ("a directory" if stat.S_ISDIR(st.st_mode) else "a device" if stat.S_ISCHR(st.st_mode)
                or stat.S_ISBLK(st.st_mode) else "a FIFO" if stat.S_ISFIFO(st.st_mode) else "not a regular file")
        raise ConfigError(f"output exists and is {kind}; give a file path", given)
    if st.st_nlink > 1:
        raise ConfigError(f"output has {st.st_nlink} hard links; replacing it would split them (copy it first, "
                          "or give another path)", given)
    return real


def resolve_output_dir(path: Pathish) -> Path:
    """A directory to write into: ``path`` resolved; ConfigError if it exists and is not a directory."""
    given = Path(path)
    real = Path(os.path.realpath(given, strict=False))
    if given.is_symlink() and not real.exists():
        raise ConfigError(f"output folder is a symlink to {real}, which does not exist", given)
    if real.exists() and not real.is_dir():
        raise ConfigError("the output folder is a file" if real.is_file() else
                          "the output folder exists and is not a directory", given)
    return real


def _input_identities(inputs: Iterable[Pathish | None]) -> dict[tuple[int, int], Path]:
    """``{(device, inode): path}`` of every existing input, and of the files directly inside input folders (an
    OpenPose folder's frames, an image folder)."""
    ids: dict[tuple[int, int], Path] = {}
    for item in inputs:
        if item is None:
            continue
        path = Path(item)
        ident = _identity(path)
        if ident is None:
            continue
        ids[ident] = path
        if path.is_dir():
            with os.scandir(path) as entries:
                for entry in entries:
                    if entry.is_file():
                        st = entry.stat()
                        ids[(st.st_dev, st.st_ino)] = Path(entry.path)
    return ids


def check_outputs(inputs: Iterable[Pathish | None], outputs: Iterable[Pathish | None],
                  folders: Iterable[Pathish | None] = ()) -> None:
    """Refuse, before any work, outputs that would destroy an input or could not be replaced safely.

    Args:
        inputs: files and folders the command reads (None entries are skipped).
        outputs: files it writes (None skipped); each is checked by :func:`resolve_output`.
        folders: output folders (None skipped); checked by :func:`resolve_output_dir`.

    Raises:
        ConfigError: an output that is one of the inputs (same resolved path or inode), or two outputs that are
            one file, or any refusal of :func:`resolve_output`.
    """
    ids = _input_identities(inputs)
    seen: dict[Path, Path] = {}
    for item in outputs:
        if item is None:
            continue
        ident = _identity(Path(item))
        if ident is not None and ident in ids:
            same = ids[ident]
            also = "" if Path(os.path.abspath(same)) == Path(os.path.abspath(item)) else f" ({same})"
            raise ConfigError(f"output is also an input{also}; writing it would destroy the input: "
                              "give another output path", item)
        real = resolve_output(item)
        if real in seen:
            raise ConfigError(f"two outputs are one file ({seen[real]} and {item})", item)
        seen[real] = Path(item)
    for folder in folders:
        if folder is not None:
            resolve_output_dir(folder)

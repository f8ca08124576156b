"""Paths the package reads from files or writes to: one check each, used everywhere.

Two kinds of path need a check before anything is read or written:

* a path that comes *from a file* (a bag's ``metadata.yaml``, a topic name turned into a CSV name):
  :func:`confined` keeps it inside the directory it belongs to. A file someone else wrote must not
  make ``sava bag repair`` overwrite ``/etc/passwd`` or ``export`` write beside the output directory.
* a path the user gives for *output* (``--out``, ``--csv``, ``--bag``): :func:`output_dir` and
  :func:`output_file` create or check it before the work starts, so a read-only directory is one line
  at once instead of a traceback after a tuning run of an hour.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path, PurePosixPath

from sava_ros.errors import SavaError
from sava_ros.files import quote


class UnsafePathError(SavaError, ValueError):
    """A path read from a file leaves the directory it must stay in (absolute, ``..``, a symlink out)."""


class OutputPathError(SavaError, OSError):
    """An output path cannot be written: a file where a directory is needed, read-only, no parent..."""


def confined(base: Path, relative: object, *, what: str) -> Path:
    """``base / relative``, refused unless it stays inside ``base`` (checked after resolving symlinks).

    ``relative`` is text from a file: it must be a non-empty relative path without ``..`` and without
    NUL, and must not resolve (through a symlink on the way) to a place outside ``base``.
    """
    if not isinstance(relative, str) or not relative or "\x00" in relative:
        raise UnsafePathError(f"{what} {quote(relative)} is not a file name")
    rel = PurePosixPath(relative)
    if rel.is_absolute() or ".." in rel.parts:
        raise UnsafePathError(f"{what} {quote(relative)} points outside {base}; only names inside it are allowed")
    full = base / rel
    try:
        inside = full.resolve().is_relative_to(base.resolve())
    except (OSError, RuntimeError) as err:  # a symlink loop
        raise UnsafePathError(f"{what} {quote(relative)} cannot be resolved inside {base}: {err}") from err
    if not inside:
        raise UnsafePathError(f"{what} {quote(relative)} is a symlink out of {base}; refusing to follow it")
    return full


def _probe_writable(directory: Path, flag: str) -> None:
    """Create and remove a file in ``directory``: the one test that also holds for root and ro mounts."""
    try:
        fd, name = tempfile.mkstemp(prefix=".sava-write-test-", dir=directory)
    except OSError as err:
        raise OutputPathError(
            f"{flag} {directory} is not writable ({err.strerror or err}); choose a directory you can write to"
        ) from err
    os.close(fd)
    os.unlink(name)


def _refuse_non_directory(path: Path, flag: str) -> None:
    """A file or a device where a directory goes is one line."""
    if path.is_file():
        raise OutputPathError(f"{flag} {path} is a file, not a directory; pass a directory path")
    if path.exists() and not path.is_dir():
        raise OutputPathError(f"{flag} {path} is not a directory; pass a directory path")


def output_dir(path: Path, *, flag: str = "--out") -> Path:
    """Create the output directory ``path`` (with parents) and check that it is writable."""
    path = Path(path)
    _refuse_non_directory(path, flag)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OutputPathError(f"{flag}: cannot create the directory {path}: {err.strerror or err}") from err
    _probe_writable(path, flag)
    return path


def output_file(path: Path, *, flag: str = "--out") -> Path:
    """Check that the file ``path`` can be written (its directory exists and is writable, it is no
    directory or device), creating nothing but missing parent directories."""
    path = Path(path)
    if path.is_dir():
        raise OutputPathError(f"{flag} {path} is a directory; pass a file name")
    if path.exists() and not path.is_file():
        raise OutputPathError(f"{flag} {path} is not a regular file; pass a file name")
    output_dir(path.parent if str(path.parent) else Path("."), flag=f"{flag} {path}: its directory")
    return path


def new_output_dir(path: Path, *, flag: str) -> Path:
    """Check that the directory ``path`` can be created (a writer creates it; an empty one may exist)."""
    path = Path(path)
    _refuse_non_directory(path, flag)
    if path.is_dir():
        try:
            used = any(path.iterdir())
        except OSError as err:
            raise OutputPathError(f"{flag} {path}: cannot read the directory: {err.strerror or err}") from err
        if used:
            raise OutputPathError(f"{flag} {path} exists and is not empty; choose a new name")
    output_dir(path.parent if str(path.parent) else Path("."), flag=f"{flag} {path}: its parent")
    return path

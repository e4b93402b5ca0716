"""Output locations named on the command line, checked and made before any work starts.

Every command that writes calls one of these after reading its options and files and before
its work (a study, a trial, a tracking session), so a bad ``--out`` costs nothing:

- ``prepare_output_dir`` for a folder of results (pso-study, swarm-study, sim run, track,
  demo). An existing folder is reused: the files the command writes (its ``--help`` names
  them) are replaced, anything else in the folder is left alone.
- ``prepare_output_file`` for one file (calibrate arena, calibrate intrinsics). An existing
  file is replaced; its folder is made if missing.

``write_durably`` writes a file whole or not at all (a crash or a full disk never leaves a
torn one; with ``sync`` it is on the disk when it returns, so a power cut keeps it too); ``overwrite_in_place`` updates a small file where no room is left for a new one.

A path that is a file where a folder is wanted (or the reverse), or a folder that cannot be
made or written, is an OutputError naming the option and the path.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

from station.errors import StationError


class OutputError(StationError):
    """An output path cannot be used; the message names the option and the path."""


def prepare_output_dir(path: str | Path, option: str = "--out") -> Path:
    """Make the folder ``path`` (and its parents) if missing; refuse one that cannot be written."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{option} {path}: is a file, not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        reason = error.strerror or type(error).__name__
        raise OutputError(f"{option} {path}: cannot make the folder: {reason}") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise OutputError(f"{option} {path}: the folder is not writable")
    return path


def prepare_output_file(path: str | Path, option: str = "--out") -> Path:
    """Make the folder of the file ``path`` if missing; refuse a folder or an unwritable file."""
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{option} {path}: is a folder; name the file to write")
    folder = path.parent
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"{option} {path}: {folder} is a file, not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        reason = error.strerror or type(error).__name__
        raise OutputError(f"{option} {path}: cannot make the folder {folder}: {reason}") from None
    writable = os.access(path, os.W_OK) if path.exists() else os.access(folder, os.W_OK | os.X_OK)
    if not writable:
        raise OutputError(f"{option} {path}: cannot write there")
    return path


def write_durably(
    path: str | Path, write: Callable[[BinaryIO], None], *, sync: bool = True
) -> Path:
    """Write ``path`` whole or not at all: ``write(file)`` fills a hidden temporary beside
    it, which is renamed over ``path`` (a crash of the process or a full disk leaves the
    earlier file, never a torn one; the temporary is removed on failure). With ``sync`` the
    file and the rename are synced to the disk first, so a power cut keeps them too."""
    path = Path(path)
    temporary = path.with_name(f".{path.name}.tmp")
    try:
        with open(temporary, "wb") as file:
            write(file)
            file.flush()
            if sync:
                os.fsync(file.fileno())
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    if sync:
        _sync_folder(path.parent)
    return path


def overwrite_in_place(path: str | Path, data: bytes) -> Path:
    """Write ``data`` over the existing file ``path``, in its own blocks (no temporary): a
    small file can still be updated on a full disk, at the risk of a torn one if the
    machine dies meanwhile."""
    path = Path(path)
    with open(path, "r+b") as file:
        file.write(data)
        file.truncate()
        file.flush()
        os.fsync(file.fileno())
    return path


def _sync_folder(folder: Path) -> None:
    """Make a rename in ``folder`` durable (nothing where a folder cannot be synced)."""
    with contextlib.suppress(OSError):
        descriptor = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(descriptor)
        finally:
            os.close(descriptor)

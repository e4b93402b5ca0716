"""Files the panel reads for a tab: only regular files that are inside a folder it was given
once every symbolic link is followed (a link out of the folder, a device, a folder: none)."""

from __future__ import annotations

import stat
from pathlib import Path


def file_inside(folder: Path, path: Path | str) -> Path | None:
    """``path`` (relative to ``folder``, or absolute) resolved, if it is a regular file inside
    ``folder``; None otherwise (whatever the reason, so a caller says nothing about it)."""
    found = _resolved(folder, path)
    try:
        return found if found is not None and stat.S_ISREG(found.stat().st_mode) else None
    except OSError:  # gone since
        return None


def folder_inside(folder: Path, path: Path | str) -> Path | None:
    """``path`` resolved, if it is a folder inside ``folder`` (or ``folder`` itself); else None."""
    found = _resolved(folder, path)
    return found if found is not None and found.is_dir() else None


def _resolved(folder: Path, path: Path | str) -> Path | None:
    """``path`` with every link followed, if it exists and lies inside ``folder``."""
    try:
        root = Path(folder).resolve(strict=True)
        found = (root / path).resolve(strict=True)
    except (OSError, RuntimeError, ValueError):  # missing, a link loop, a NUL in the name
        return None
    return found if found.is_relative_to(root) else None

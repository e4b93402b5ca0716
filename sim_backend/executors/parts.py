"""A study folder's finished chunks: one Parquet part per chunk and table, and the settings.

``PartStore.open(folder, settings, tables)`` reuses a folder whose parts were made with the same
settings; one made with other settings is refused, naming every key that differs. The folder
and its settings file are written with the first part. A part is
written to a temporary name and renamed, its tables one by one, so a chunk counts as finished
only when all its tables are there: a study killed at any point resumes where it stopped, and a
chunk written twice (a retried task) leaves one copy.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import pandas as pd

from ohc_protocol.files import load_json_file
from sim_backend.errors import SimError

PARTS_FOLDER = "parts"  # a study's parts, under its output folder
SETTINGS_FILE = "settings.json"


class PartsError(SimError):
    """A study folder cannot be used: other settings, or unreadable (the message says which)."""


def flatten(settings: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested settings as one level of dotted keys (``world.comms.radius_mm``)."""
    flat: dict[str, Any] = {}
    for key, value in settings.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten(value, f"{name}."))
        else:
            flat[name] = value
    return flat


def differences(here: Mapping[str, Any], there: Mapping[str, Any]) -> list[str]:
    """``key (here A, there B)`` for every dotted key whose value differs, in key order."""
    a, b = flatten(here), flatten(there)
    lines = []
    for key in sorted(a.keys() | b.keys()):
        mine, theirs = a.get(key, _UNSET), b.get(key, _UNSET)
        if mine != theirs:
            lines.append(f"{key} (here {_shown(mine)}, there {_shown(theirs)})")
    return lines


_UNSET = object()


def _shown(value: Any) -> str:
    """A setting's value as it reads in a message."""
    return "unset" if value is _UNSET else json.dumps(value)


def safe_name(key: str) -> str:
    """A part's key as a file name (letters, digits, ``.-_`` and ``+``)."""
    return re.sub(r"[^A-Za-z0-9.+_-]", "_", key)


class PartStore:
    """The finished chunks of one study under ``folder``; each chunk holds ``tables``."""

    def __init__(self, folder: Path, tables: tuple[str, ...], settings: Mapping[str, Any]) -> None:
        self.folder = Path(folder)
        self.tables = tables
        self.settings = settings

    @classmethod
    def open(
        cls,
        folder: str | Path,
        settings: Mapping[str, Any],
        tables: Iterable[str] = ("runs",),
        what: str | None = None,
    ) -> PartStore:
        """The store in ``folder`` for a study of ``settings`` (JSON values); ``what`` names
        the folder in errors (e.g. the option the user typed)."""
        folder = Path(folder)
        where = what or str(folder)
        settings = json.loads(json.dumps(settings))
        path = folder / SETTINGS_FILE
        if path.exists():
            there = load_json_file(path, what="study settings", error=PartsError)
            diff = differences(settings, there)
            if diff:
                raise PartsError(
                    f"{where}: holds a study made with other settings: {'; '.join(diff)} "
                    f"(use another folder, or delete {folder} to start again)"
                )
        return cls(folder, tuple(tables), settings)

    def _path(self, key: str, table: str) -> Path:
        return self.folder / f"{safe_name(key)}.{table}.parquet"

    def has(self, key: str) -> bool:
        """Whether chunk ``key`` finished (all its tables are written)."""
        return all(self._path(key, table).exists() for table in self.tables)

    def write(self, key: str, frames: Mapping[str, pd.DataFrame]) -> None:
        """Write chunk ``key``'s tables, each one whole or not at all (the settings first, with
        the first chunk)."""
        settings = self.folder / SETTINGS_FILE
        if not settings.exists():
            self.folder.mkdir(parents=True, exist_ok=True)
            text = json.dumps(self.settings, indent=2) + "\n"
            _replace(settings, lambda tmp: tmp.write_text(text))
        for table in self.tables:
            frame = frames[table]
            _replace(self._path(key, table), lambda tmp, f=frame: f.to_parquet(tmp, index=False))

    def read(self, key: str) -> dict[str, pd.DataFrame]:
        """Chunk ``key``'s tables."""
        return {table: pd.read_parquet(self._path(key, table)) for table in self.tables}


def _replace(path: Path, write) -> None:
    """``write(tmp)`` then rename tmp to ``path``, so ``path`` is never half written."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)

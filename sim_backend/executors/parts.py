"""A study folder's finished chunks: one Parquet part per chunk and table, and the settings.

``PartStore.open(folder, settings, tables)`` reuses a folder whose parts were made with the same
settings; one made with other settings is refused, naming every key that differs. The folder
and its settings file are written with the first part. A part is
written to a temporary name and renamed, its tables one by one, so a chunk counts as finished
only when all its tables are there: a study killed at any point resumes where it stopped, and a
chunk written twice (a retried task) leaves one copy.

Each part carries in its Parquet key-value metadata the chunk key, the table and a digest of
the settings it was made with. Opening a folder reads every part back and checks those: a
part that is empty, truncated, another chunk's or another study's is deleted and reported (one
line each), so its chunk is computed again. A full disk while writing is a DiskFullError that
names the folder; the parts written before it are kept.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import re
import sys
from collections.abc import Callable, Iterable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any, BinaryIO

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from ohc_protocol.files import load_json_file
from sim_backend.errors import SimError

PARTS_FOLDER = "parts"  # a study's parts, under its output folder
SETTINGS_FILE = "settings.json"
PART_METADATA = b"kilostation.part"  # the Parquet key-value metadata a part carries
DISK_FULL = frozenset({errno.ENOSPC, errno.EDQUOT})


class PartsError(SimError):
    """A study folder cannot be used: other settings, or unreadable (the message says which)."""


class DiskFullError(PartsError):
    """The disk (or the user's quota) is full: a file of a study could not be written."""


def say(line: str) -> None:
    """A line for the user on stderr (the default ``report`` of a store)."""
    print(line, file=sys.stderr)


@contextmanager
def disk_full_is_one_line(folder: Path, what: str, kept: str) -> Iterator[None]:
    """Turn a full disk while writing under ``folder`` into a DiskFullError of one line that
    names ``what`` (the option the user typed) and the folder, and says ``kept``."""
    try:
        yield
    except OSError as error:
        if error.errno not in DISK_FULL:
            raise
        raise DiskFullError(f"{what}: the disk is full: cannot write in {folder}; {kept}") from None


def open_for_writing(path: Path) -> BinaryIO:
    """The file a part or the settings are written into (the seam where the disk meets us)."""
    return open(path, "wb")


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


def settings_digest(settings: Mapping[str, Any]) -> str:
    """A digest of settings (JSON values) that does not depend on the order of their keys."""
    text = json.dumps(settings, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


class PartStore:
    """The finished chunks of one study under ``folder``; each chunk holds ``tables``."""

    opener: Callable[[Path], BinaryIO] = staticmethod(open_for_writing)

    def __init__(
        self,
        folder: Path,
        tables: tuple[str, ...],
        settings: Mapping[str, Any],
        what: str | None = None,
    ) -> None:
        self.folder = Path(folder)
        self.tables = tables
        self.settings = settings
        self.what = what or str(self.folder)
        self.digest = settings_digest(settings)

    @classmethod
    def open(
        cls,
        folder: str | Path,
        settings: Mapping[str, Any],
        tables: Iterable[str] = ("runs",),
        what: str | None = None,
        report: Callable[[str], None] = say,
    ) -> PartStore:
        """The store in ``folder`` for a study of ``settings`` (JSON values); ``what`` names
        the folder in errors (e.g. the option the user typed). Damaged parts are deleted, each
        told to ``report`` in one line, so that their chunks are computed again."""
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
        store = cls(folder, tuple(tables), settings, where)
        for part, fault in store.damaged_parts():
            part.unlink(missing_ok=True)
            report(f"{where}: part {part.name} {fault}: its chunk is computed again")
        return store

    def _path(self, key: str, table: str) -> Path:
        return self.folder / f"{safe_name(key)}.{table}.parquet"

    def has(self, key: str) -> bool:
        """Whether chunk ``key`` finished (all its tables are written)."""
        return all(self._path(key, table).exists() for table in self.tables)

    def write(self, key: str, frames: Mapping[str, pd.DataFrame]) -> None:
        """Write chunk ``key``'s tables, each one whole or not at all (the settings first, with
        the first chunk); a full disk is a DiskFullError, the chunks written before it kept."""
        kept = "the finished chunks there are kept: free some space and run the same command again"
        with disk_full_is_one_line(self.folder, self.what, kept):
            settings = self.folder / SETTINGS_FILE
            if not settings.exists():
                self.folder.mkdir(parents=True, exist_ok=True)
                text = (json.dumps(self.settings, indent=2) + "\n").encode()
                _replace(settings, self.opener, lambda sink: sink.write(text))
            for table in self.tables:
                arrow = self._stamped(key, table, frames[table])
                _replace(
                    self._path(key, table),
                    self.opener,
                    lambda sink, a=arrow: pq.write_table(a, sink),
                )

    def read(self, key: str) -> dict[str, pd.DataFrame]:
        """Chunk ``key``'s tables."""
        return {table: pd.read_parquet(self._path(key, table)) for table in self.tables}

    def _stamped(self, key: str, table: str, frame: pd.DataFrame) -> pa.Table:
        """``frame`` as an Arrow table whose metadata names its chunk, table and settings."""
        arrow = pa.Table.from_pandas(frame, preserve_index=False)
        stamp = json.dumps({"key": key, "table": table, "settings": self.digest}).encode()
        return arrow.replace_schema_metadata(
            {**(arrow.schema.metadata or {}), PART_METADATA: stamp}
        )

    def damaged_parts(self) -> list[tuple[Path, str]]:
        """Every part in the folder that does not read, or whose metadata names another chunk,
        table or settings than its file name and this store say, with what is wrong."""
        damaged = []
        for table in self.tables:
            for path in sorted(self.folder.glob(f"*.{table}.parquet")):
                fault = self._fault(path, path.name.removesuffix(f".{table}.parquet"), table)
                if fault is not None:
                    damaged.append((path, fault))
        return damaged

    def _fault(self, path: Path, name: str, table: str) -> str | None:
        """What is wrong with the part at ``path`` (None: it is chunk ``name``'s ``table``)."""
        if path.stat().st_size == 0:
            return "is empty"
        try:
            metadata = pq.read_table(path).schema.metadata or {}
        except (OSError, pa.ArrowException) as error:
            return f"does not read as Parquet ({_first_sentence(error)})"
        try:
            stamp = json.loads(metadata[PART_METADATA])
        except (KeyError, ValueError):
            return "does not say which chunk it holds"
        if safe_name(str(stamp.get("key"))) != name or stamp.get("table") != table:
            return f"holds chunk {stamp.get('key')}'s {stamp.get('table')} table"
        if stamp.get("settings") != self.digest:
            return "was made with other settings"
        return None


def _first_sentence(error: BaseException) -> str:
    """An error's message up to its first full stop (Arrow's run on)."""
    return str(error).split(". ")[0].rstrip(".")


def _replace(
    path: Path, opener: Callable[[Path], BinaryIO], write: Callable[[BinaryIO], Any]
) -> None:
    """``write(sink)`` into a temporary file then rename it to ``path``, so ``path`` is never
    half written."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with opener(tmp) as sink:
            write(sink)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)

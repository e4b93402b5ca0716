"""What a calibration procedure needs besides the backend: where it keeps what it measured
(the lab folder), how it reports progress, how it learns that the user wants to stop, and
where it says what it noticed.

A lab folder holds one JSON file per procedure (``roster.json``, ``motors.json``, ...),
rewritten atomically after every step, so an interrupted procedure resumes where it stopped,
and the results a lab keeps (``roster.toml``, ``profiles/<uid>.json``).
"""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from calibration.errors import CalibrationError, Interrupted
from ohc_protocol.files import load_json_file

Progress = Callable[[float, str], None]  # (lab seconds of the plan done, what is being done)


class LabFolder:
    """A lab's calibration folder: JSON records by name, written atomically."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if self.path.exists() and not self.path.is_dir():
            raise CalibrationError(f"lab folder {self.path}: exists and is not a folder")
        self.path.mkdir(parents=True, exist_ok=True)

    def __repr__(self) -> str:
        return f"LabFolder({str(self.path)!r})"

    def file(self, name: str) -> Path:
        """The path of ``name`` inside the folder."""
        return self.path / name

    def load(self, name: str) -> dict[str, Any] | None:
        """The JSON record ``name``, or None when it was never written."""
        path = self.file(name)
        if not path.exists():
            return None
        return load_json_file(path, what="lab folder record", error=CalibrationError)

    def save(self, name: str, record: dict[str, Any]) -> Path:
        """Write ``record`` as JSON to ``name`` (a temporary file renamed over it)."""
        path = self.file(name)
        path.parent.mkdir(parents=True, exist_ok=True)
        temporary = path.with_name(path.name + ".part")
        temporary.write_text(json.dumps(record, indent=1, sort_keys=True) + "\n")
        os.replace(temporary, path)
        return path


class Session:
    """A procedure's lab folder, progress reporter, stop request and notifier."""

    def __init__(
        self,
        folder: LabFolder | str | Path,
        *,
        progress: Progress | None = None,
        cancel: Callable[[], bool] | None = None,
        notify: Callable[[str], None] | None = None,
    ) -> None:
        self.folder = folder if isinstance(folder, LabFolder) else LabFolder(folder)
        self._progress = progress
        self._cancel = cancel
        self._notify = notify or _to_stderr
        self.notes: list[str] = []

    def advance(self, lab_s: float, what: str) -> None:
        """Report ``lab_s`` more lab seconds of the plan done, doing ``what``."""
        if self._progress is not None:
            self._progress(lab_s, what)

    def check_cancel(self) -> None:
        """Raise ``Interrupted`` if the user asked to stop (call between steps)."""
        if self._cancel is not None and self._cancel():
            raise Interrupted("stopped on request; what was measured is kept in the lab folder")

    def note(self, text: str) -> None:
        """Say something the user should know (and keep it for the report)."""
        self.notes.append(text)
        self._notify(text)


def _to_stderr(text: str) -> None:
    print(f"calibration: {text}", file=sys.stderr)

"""The roster: which tag is on which robot (kilo uid) and how the tag was turned when stuck on.

A roster file is TOML, one table per robot::

    [[robot]]
    tag = 12                 # AprilTag id on the robot
    uid = 3                  # the robot's kilo_uid
    heading_offset_deg = 90  # robot heading = tag heading + offset (CCW)

A tag or uid listed twice is an error naming both entries.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ohc_protocol.files import load_toml_file, validate_file
from vision_tracker.errors import RosterError

# The largest AprilTag family (52h13) has 48,714 ids; 16 bits hold every family's.
MAX_TAG_ID = 0xFFFF


class RosterEntry(BaseModel):
    """One robot: its tag id, its kilo uid and its tag's heading offset (degrees, CCW)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    tag: int = Field(ge=0, le=MAX_TAG_ID)
    uid: int = Field(ge=0, le=0xFFFF)
    heading_offset_deg: float = 0.0


class RosterFile(BaseModel):
    """The layout of a roster file: a list of ``[[robot]]`` tables."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    robot: list[RosterEntry]


@dataclass(frozen=True)
class Lookup:
    """Roster rows of detected tags: ``index`` (N,) into the roster, -1 where the tag is unknown."""

    index: np.ndarray
    known: np.ndarray


class Roster:
    """Tag id -> (uid, heading offset) with array lookups for many detections at once."""

    def __init__(self, entries: list[RosterEntry], source: str = "roster") -> None:
        _check_unique(entries, source)
        self.entries = tuple(entries)
        self.source = source
        self.tags = np.array([e.tag for e in entries], dtype=np.int64)
        self.uids = np.array([e.uid for e in entries], dtype=np.int64)
        self.heading_offsets_rad = np.deg2rad([e.heading_offset_deg for e in entries])
        size = int(self.tags.max()) + 1 if len(entries) else 1
        self._row_of_tag = np.full(size, -1, dtype=np.int64)
        self._row_of_tag[self.tags] = np.arange(len(entries))

    def __len__(self) -> int:
        return len(self.entries)

    @classmethod
    def from_tags(cls, tags: list[int], uids: list[int] | None = None) -> Roster:
        """A roster with tag i on robot uids[i] (by default uid = tag) and no heading offsets."""
        uids = list(tags) if uids is None else list(uids)
        entries = [RosterEntry(tag=t, uid=u) for t, u in zip(tags, uids, strict=True)]
        return cls(entries, "roster")

    @classmethod
    def load(cls, path: str | Path) -> Roster:
        """Read a TOML roster; errors name the file, and the line or entry at fault."""
        data = load_toml_file(path, what="roster file", error=RosterError)
        parsed = validate_file(RosterFile, data, path, what="roster file", error=RosterError)
        return cls(parsed.robot, str(path))

    def save(self, path: str | Path) -> Path:
        """Write the roster as TOML."""
        path = Path(path)
        lines = []
        for e in self.entries:
            lines += ["[[robot]]", f"tag = {e.tag}", f"uid = {e.uid}"]
            lines += [f"heading_offset_deg = {e.heading_offset_deg!r}", ""]
        path.write_text("\n".join(lines))
        return path

    def lookup(self, tag_ids: np.ndarray) -> Lookup:
        """Roster rows of tag ids (N,), vectorised; unknown ids get -1."""
        ids = np.asarray(tag_ids, dtype=np.int64)
        inside = (ids >= 0) & (ids < len(self._row_of_tag))
        index = np.full(ids.shape, -1, dtype=np.int64)
        index[inside] = self._row_of_tag[ids[inside]]
        return Lookup(index, index >= 0)


def _check_unique(entries: list[RosterEntry], source: str) -> None:
    """No tag and no uid may appear twice; the error names both robot entries."""
    for field in ("tag", "uid"):
        first_at: dict[int, int] = {}
        for position, entry in enumerate(entries):
            value = getattr(entry, field)
            if value in first_at:
                raise RosterError(
                    f"{source}: robot[{first_at[value]}] and robot[{position}] "
                    f"both have {field} {value}"
                )
            first_at[value] = position

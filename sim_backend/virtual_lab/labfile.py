"""The lab file: what a lab user knows about a lab, and nothing more (JSON).

Written by ``kilostation virtual-lab --describe lab.json`` (``VirtualLab.write_description``)
and read by the station in place of a port, a camera and an arena layout. Any lab, virtual or
real, can be described so: the serial port, the camera URL, the time scale, the camera's
height, the arena with its corner tags, the roster of tags stuck on the robots, and the size
and height of the robots' tags,
where their LEDs sit, the robot wired to the PC for its debug output (``listener``: its uid
and the debug serial port) and whether the robots are hardware. Hidden truths never appear
here.
"""

from __future__ import annotations

import json
from pathlib import Path

from pydantic import Field, model_validator

from ohc_protocol.files import load_json_file, validate_file
from ohc_protocol.strict import StrictModel
from sim_backend.errors import SimError


class LabFileError(SimError):
    """A lab file that cannot be read or holds a wrong key or value (the message names it)."""


class CornerTags(StrictModel):
    """The arena's corner tags: family, side (mm), ids and centres (x_mm, y_mm), in order."""

    family: str = Field(min_length=1)
    size_mm: float = Field(gt=0)
    ids: tuple[int, ...] = Field(min_length=4)
    centres_mm: tuple[tuple[float, float], ...]

    @model_validator(mode="after")
    def _one_centre_per_id(self) -> CornerTags:
        if len(self.centres_mm) != len(self.ids):
            raise ValueError(f"{len(self.ids)} ids but {len(self.centres_mm)} centres_mm")
        return self


class ArenaFacts(StrictModel):
    """The arena's size (mm, centred at the origin), its corner tags and its obstacles
    (x_min_mm, y_min_mm, x_max_mm, y_max_mm each)."""

    width_mm: float = Field(gt=0)
    height_mm: float = Field(gt=0)
    corner_tags: CornerTags
    obstacles: tuple[tuple[float, float, float, float], ...] = ()


class RosterLine(StrictModel):
    """One robot: the tag stuck on it and its uid."""

    tag: int = Field(ge=0)
    uid: int = Field(ge=0, le=0xFFFF)


class Listener(StrictModel):
    """The robot wired to the PC (``calibrate distance``'s listener): its uid and the serial
    port its debug output arrives on (38400 8N1; a pty on a virtual lab)."""

    uid: int = Field(ge=0, le=0xFFFF)
    debug_port: str = Field(min_length=1)


class LabFile(StrictModel):
    """A lab's description; ``camera`` is None for a lab without a camera stream."""

    port: str = Field(min_length=1)
    camera: str | None
    time_scale: float = Field(gt=0)
    camera_height_mm: float = Field(gt=0)
    arena: ArenaFacts
    roster: tuple[RosterLine, ...]
    robot_tag_size_mm: float = Field(gt=0)
    robot_tag_height_mm: float = Field(ge=0)
    # where the LED sits on a robot: mm forward of its centre and mm to its left
    robot_led_position_mm: tuple[float, float] = (14.5, 0.0)
    listener: Listener | None = None  # None: no robot's debug port is wired
    hardware: bool = False  # real robots (the real backend); False: a virtual lab's

    @property
    def backend(self) -> str:
        """The backend a lab file implies: ``real`` for hardware, else ``virtual``."""
        return "real" if self.hardware else "virtual"

    @model_validator(mode="after")
    def _distinct_roster(self) -> LabFile:
        for key in ("tag", "uid"):
            values = [getattr(line, key) for line in self.roster]
            if len(set(values)) != len(values):
                raise ValueError(f"roster: a {key} appears twice")
        return self

    def write(self, path: str | Path) -> Path:
        """Write the file as JSON; returns its path."""
        path = Path(path)
        path.write_text(json.dumps(self.model_dump(mode="json"), indent=2) + "\n")
        return path


def load_lab_file(path: str | Path) -> LabFile:
    """A lab file, validated; a bad file is one ``LabFileError`` naming the file and the keys."""
    data = load_json_file(path, what="lab file", error=LabFileError)
    return validate_file(LabFile, data, path, what="lab file", error=LabFileError)

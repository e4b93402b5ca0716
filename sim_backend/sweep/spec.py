"""A sweep file: the base study, then a grid (every combination) or a list of points.

    [study]                 # every point's settings unless it sets its own
    runs = 20
    duration_s = 200
    algorithm = "s-cpvm"

    [grid]                  # or [[points]] tables, one per point
    robots = [30, 100]
    comms_radius_mm = [50.0, 70.0, 90.0]

Parameters (``PARAMETERS``): the study's robots, runs, duration_s, seed, field, preset
(thesis, kilobot or kilombo: the rule set and motion figures), transmitters, classify, count
and algorithm (one; default all four); the condition's distance_noise (mm) and msg_success
(with neither, the four headline conditions); the world's arena_width_mm, arena_height_mm and
comms_radius_mm, and any world setting by its path (``world.comms.period_ticks``, one rule such
as ``world.contacts.model``), except those the preset sets (``PRESET_PATHS``).
"""

from __future__ import annotations

import difflib
import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from ohc_protocol.files import load_toml_file
from sim_backend.errors import SimError
from sim_backend.executors.parts import flatten
from sim_backend.study.config import Condition, StudyConfig
from sim_backend.world.config import WorldConfig

STUDY_FIELDS = (
    "robots",
    "runs",
    "duration_s",
    "seed",
    "field",
    "preset",
    "transmitters",
    "classify",
    "count",
)
WORLD_ALIASES = {
    "arena_width_mm": "world.arena.width_mm",
    "arena_height_mm": "world.arena.height_mm",
    "comms_radius_mm": "world.comms.radius_mm",
}
PRESET_PATHS = ("world.rules", "world.motion.preset")  # set by the point's preset
MAX_POINTS = 10_000  # a larger grid is a typo
PARAMETERS = (*STUDY_FIELDS, "algorithm", "distance_noise", "msg_success", *WORLD_ALIASES)


class SweepSpecError(SimError):
    """A sweep file is wrong (the message names the file, the table and the key)."""


@dataclass(frozen=True)
class SweepPoint:
    """One point of a sweep: its name (its folder), the values it sets, and its study."""

    name: str
    values: dict[str, Any]
    study: StudyConfig


@dataclass(frozen=True)
class Sweep:
    """A sweep's points, in order, and the parameters that vary between them."""

    points: tuple[SweepPoint, ...]
    swept: tuple[str, ...]


def check_name(name: str, where: str) -> None:
    """Refuse a parameter that is neither a known name nor a world path (did you mean?)."""
    if name in PARAMETERS:
        return
    if name in PRESET_PATHS:
        raise SweepSpecError(
            f"{where}: {name!r} is set by the preset (sweep preset = thesis, kilobot or kilombo)"
        )
    if name.startswith("world."):
        section, _, key = name.removeprefix("world.").partition(".")
        model = WorldConfig.model_fields.get(section)
        inner = getattr(model.annotation, "model_fields", {}) if model else {}
        if (key and key in inner) or (not key and model and not inner):
            return
    close = difflib.get_close_matches(name, PARAMETERS, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else f" (parameters: {', '.join(PARAMETERS)})"
    raise SweepSpecError(f"{where}: unknown parameter {name!r}{hint}")


def study_for(values: Mapping[str, Any], where: str) -> StudyConfig:
    """The study of one point's values (base settings with the point's own on top)."""
    try:
        return _study(values)
    except (ValidationError, TypeError, ValueError) as error:
        if isinstance(error, ValidationError):
            detail = "; ".join(
                f"{'.'.join(str(p) for p in item['loc'])}: {item['msg']}" for item in error.errors()
            )
        else:
            detail = str(error)
        raise SweepSpecError(f"{where}: {detail}") from None


def _study(values: Mapping[str, Any]) -> StudyConfig:
    """The StudyConfig of a point's values (pydantic refuses what does not fit)."""
    settings: dict[str, Any] = {key: values[key] for key in STUDY_FIELDS if key in values}
    if "algorithm" in values:
        settings["algorithms"] = (values["algorithm"],)
    if "distance_noise" in values or "msg_success" in values:
        settings["conditions"] = (
            Condition(
                distance_noise=values.get("distance_noise", 0.0),
                msg_success=values.get("msg_success", 1.0),
            ),
        )
    world: dict[str, Any] = {}
    for key, value in values.items():
        path = WORLD_ALIASES.get(key, key)
        if path.startswith("world."):
            section, _, field = path.removeprefix("world.").partition(".")
            if field:
                world.setdefault(section, {})[field] = value
            else:
                world[section] = value
    if world:
        settings["world"] = WorldConfig.model_validate(world)
    return StudyConfig(**settings)


def _table(data: Mapping[str, Any], name: str, source: str) -> dict[str, Any]:
    """A table of the file (empty if absent); every key a known parameter."""
    table = data.get(name, {})
    if not isinstance(table, Mapping):
        raise SweepSpecError(f"{source}: [{name}] must be a table of parameters")
    table = flatten(table)  # TOML's dotted keys (world.comms.radius_mm) arrive nested
    for key in table:
        check_name(key, f"{source}: [{name}]")
    return table


def parse_sweep(data: Mapping[str, Any], source: str) -> Sweep:
    """The sweep a file's tables describe (``source`` names the file in errors)."""
    unknown = set(data) - {"study", "grid", "points"}
    if unknown:
        raise SweepSpecError(
            f"{source}: unknown table(s) {', '.join(sorted(unknown))} (use study, grid or points)"
        )
    base = _table(data, "study", source)
    grid = _table(data, "grid", source)
    listed = data.get("points", [])
    if grid and listed:
        raise SweepSpecError(f"{source}: give [grid] or [[points]], not both")
    if grid:
        for key, values in grid.items():
            if not isinstance(values, list) or not values:
                raise SweepSpecError(f"{source}: [grid] {key} must be a non-empty list of values")
        count = math.prod(len(values) for values in grid.values())
        if count > MAX_POINTS:
            raise SweepSpecError(f"{source}: [grid] makes {count} points (at most {MAX_POINTS})")
        rows = [dict(zip(grid, combo, strict=True)) for combo in itertools.product(*grid.values())]
    elif listed:
        if not isinstance(listed, list) or not all(isinstance(p, Mapping) for p in listed):
            raise SweepSpecError(f"{source}: [[points]] must be tables of parameters")
        rows = [flatten(point) for point in listed]
        for k, row in enumerate(rows):
            for key in row:
                check_name(key, f"{source}: point {k + 1}")
    else:
        raise SweepSpecError(f"{source}: no points: give a [grid] or [[points]] tables")
    swept = tuple(dict.fromkeys(key for row in rows for key in row))
    points = []
    for k, row in enumerate(rows):
        values = {**base, **row}
        where = f"{source}: point {k + 1} ({_label(row)})"
        points.append(SweepPoint(name=f"p{k:03d}", values=values, study=study_for(values, where)))
    return Sweep(points=tuple(points), swept=swept)


def _label(row: Mapping[str, Any]) -> str:
    """A point's own values as ``key=value`` pairs."""
    return ", ".join(f"{key}={value}" for key, value in row.items())


def load_sweep(path: str | Path) -> Sweep:
    """The sweep in a TOML file; every error names the file."""
    data = load_toml_file(path, what="sweep file", error=SweepSpecError)
    return parse_sweep(data, f"sweep file {path}")

"""Importing a Kilombo ``kilombo.json`` as a world configuration.

The imported world runs under Kilombo's rules (``sim_backend.world.rules``, the ``kilombo``
preset) unless ours are asked for. Simulation keys map onto ``WorldConfig`` (nBots,
formation, randSeed, commsRadius, msgSuccessRate, distanceNoise, distanceCoefficient, speed,
speedVariation, turnRate, turnOffsetVariation, turnSlopeVariation, pushDisplacement, and
timeStep under Kilombo's rules); simulationTime becomes the trial's duration; under our
rules timeStep is kept as information, as are stateFileName and stateFileSteps; useGrid
sets how often a touching pair is pushed per step; the formation is placed Kilombo's way
(``sim_backend.world.kilombo_formation``) from displayWidth, displayHeight and
distributePercent, and a bots file (``load_kilombo_bots``) gives explicit start poses.
Display-only keys are accepted and ignored; any other key is an error naming it.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, StrictFloat, StrictInt, StrictStr

from ohc_protocol.files import load_json_file, validate_file
from sim_backend.world.config import (
    TICKS_PER_SECOND,
    CommsConfig,
    ConfigError,
    ContactConfig,
    FormationConfig,
    MotionConfig,
    WorldConfig,
)
from sim_backend.world.kilombo_formation import KILOMBO_FORMATIONS, kilombo_heading, random_box
from sim_backend.world.rules import apply_preset, resolve_rules

DISPLAY_KEYS = frozenset(
    {
        "GUI", "showComms", "showCommsRadius", "showHistory", "histLength", "storeHistory",
        "stepsPerFrame", "screenshotPeriod", "imageName", "fullscreen",
        "displayWidthPercent", "displayHeightPercent", "colorscheme",
        "bot_name", "finalImage",
    }
)  # fmt: skip
FORMATIONS = (*KILOMBO_FORMATIONS, "grid")  # grid: our lattice (Kilombo has none)
DISPLAY_SIDE_MM = 500  # distribution.c's default displayWidth and displayHeight
DISTRIBUTE_PERCENT = 0.2  # distribution.c's default share of the display for "random"

Number = StrictFloat  # a JSON number: strict floats take integers too, not strings or booleans
WHAT = "kilombo file"


class KilomboFile(BaseModel):
    """The simulation keys of a kilombo.json, with their JSON types."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    nBots: StrictInt | None = Field(None, ge=1, le=10_000)
    formation: StrictStr | None = None
    randSeed: StrictInt | None = Field(None, ge=0)
    simulationTime: Number | None = Field(None, gt=0)
    timeStep: Number | None = Field(None, gt=0, le=1)
    commsRadius: Number | None = Field(None, gt=0)
    msgSuccessRate: Number | None = Field(None, ge=0, le=1)
    distanceNoise: Number | None = Field(None, ge=0)
    distanceCoefficient: Number | None = Field(None, gt=0)
    speed: Number | None = Field(None, ge=0)
    speedVariation: Number | None = Field(None, ge=0)
    turnRate: Number | None = Field(None, ge=0)
    turnOffsetVariation: Number | None = Field(None, ge=0)
    turnSlopeVariation: Number | None = Field(None, ge=0)
    pushDisplacement: Number | None = Field(None, ge=0)
    useGrid: StrictInt | None = Field(None, ge=0, le=1)
    displayWidth: StrictInt | None = Field(None, ge=1)
    displayHeight: StrictInt | None = Field(None, ge=1)
    distributePercent: Number | None = Field(None, gt=0)
    stateFileName: StrictStr | None = None
    stateFileSteps: StrictInt | None = Field(None, ge=0)


@dataclass(frozen=True)
class KilomboImport:
    """A world imported from kilombo.json, with the keys that are not part of a world."""

    world: WorldConfig
    duration_s: float | None
    time_step_s: float | None
    state_file: str | None
    state_file_steps: int | None
    ignored_keys: tuple[str, ...]


def _check_keys(path: Path, data: dict) -> dict:
    """The simulation keys; an unknown key is an error naming it (with a did-you-mean)."""
    known = set(KilomboFile.model_fields)
    simulation = {}
    for key, value in data.items():
        if key in DISPLAY_KEYS:
            continue
        if key not in known:
            close = difflib.get_close_matches(key, sorted(known | DISPLAY_KEYS), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ConfigError(f"{WHAT} {path}: unknown key {key!r}{hint}")
        simulation[key] = value
    return simulation


def load_kilombo_bots(path: str | Path) -> tuple[tuple[float, float, float], ...]:
    """The start poses of a Kilombo bots file (its ``-b``: an object whose ``bot_states``
    list each robot's ID, x_position, y_position and compass direction, as Kilombo's
    state files do), in our axes (x_mm, y_mm, theta_rad); IDs must be 0 .. n-1 in order."""
    path = Path(path)
    what = "kilombo bots file"
    data = load_json_file(path, what=what, error=ConfigError)
    states = data.get("bot_states") if isinstance(data, dict) else None
    if not isinstance(states, list) or not states:
        raise ConfigError(f"{what} {path}: expected an object with a non-empty bot_states list")
    rows = []
    for i, bot in enumerate(states):
        keys = ("ID", "x_position", "y_position", "direction")
        values = [bot.get(key) if isinstance(bot, dict) else None for key in keys]
        bad = [key for key, v in zip(keys, values, strict=True) if not _is_number(v)]
        if bad:
            raise ConfigError(f"{what} {path}: bot_states[{i}]: {bad[0]} must be a number")
        if values[0] != i:
            raise ConfigError(f"{what} {path}: bot_states[{i}]: ID {values[0]} (IDs must be 0 .. n-1 in order)")  # fmt: skip
        rows.append(values[1:])
    poses = np.array(rows, dtype=float)
    if not np.isfinite(poses).all():
        raise ConfigError(f"{what} {path}: poses must be finite numbers")
    poses[:, 2] = kilombo_heading(poses[:, 2])
    return tuple(tuple(float(v) for v in row) for row in poses)


def _is_number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def load_kilombo(
    path: str | Path,
    base: WorldConfig | None = None,
    rules: str = "kilombo",
    bots: str | Path | None = None,
) -> KilomboImport:
    """Read a kilombo.json onto ``base`` (default: the thesis world) under Kilombo's rules,
    or under ours with ``rules="station"`` (``base``'s own); ``bots``, a Kilombo bots file,
    gives the robots and their start poses instead of nBots and the formation."""
    path = Path(path)
    data = load_json_file(path, what=WHAT, error=ConfigError)
    if not isinstance(data, dict):
        raise ConfigError(
            f"{WHAT} {path}: expected a JSON object of settings, got {type(data).__name__}"
        )
    simulation = _check_keys(path, data)
    parsed = validate_file(KilomboFile, simulation, path, what=WHAT, error=ConfigError)
    if parsed.formation is not None and parsed.formation not in FORMATIONS:
        raise ConfigError(
            f"{WHAT} {path}: formation: unknown formation {parsed.formation!r} (choose from {', '.join(FORMATIONS)})"
        )
    world = base or WorldConfig()
    if rules == "kilombo":
        world = apply_preset(world, "kilombo")
    world = _to_world(parsed, world, f"{WHAT} {path}")
    if bots is not None:
        poses = load_kilombo_bots(bots)
        formation = world.formation.model_copy(
            update=dict(kind="poses", placement="kilombo", poses=poses)
        )
        world = world.model_copy(update=dict(robots=len(poses), formation=formation))
    return KilomboImport(
        world=world,
        duration_s=None if parsed.simulationTime is None else float(parsed.simulationTime),
        time_step_s=None if parsed.timeStep is None else float(parsed.timeStep),
        state_file=parsed.stateFileName,
        state_file_steps=parsed.stateFileSteps,
        ignored_keys=tuple(sorted(set(data) & DISPLAY_KEYS)),
    )


def _to_world(k: KilomboFile, base: WorldConfig, where: str) -> WorldConfig:
    """Map Kilombo's settings onto a WorldConfig."""
    motion = base.motion.model_dump()
    if k.speed is not None:
        motion["speed_mm_s"] = float(k.speed)
    if k.speedVariation is not None:
        speed = motion["speed_mm_s"] or (k.speed or 7.0)
        motion["speed_spread"] = float(k.speedVariation) / speed if speed else 0.0
    if k.turnRate is not None:
        motion["turn_deg_s"] = float(k.turnRate)
    if k.turnOffsetVariation is not None:
        motion["offset_spread"] = float(k.turnOffsetVariation)
    if k.turnSlopeVariation is not None:
        motion["slope_spread"] = float(k.turnSlopeVariation)
    comms = base.comms.model_dump()
    for key, name in (
        ("commsRadius", "radius_mm"),
        ("msgSuccessRate", "msg_success"),
        ("distanceNoise", "distance_noise_mm"),
        ("distanceCoefficient", "distance_coefficient"),
    ):
        value = getattr(k, key)
        if value is not None:
            comms[name] = float(value)
    contacts = base.contacts.model_dump()
    if k.pushDisplacement is not None:
        contacts["push_displacement"] = float(k.pushDisplacement)
    contacts["pair_pushes"] = 1 if k.useGrid == 0 else 2
    formation = _formation(k, base.formation, where)
    time_step = base.time_step_s
    if k.timeStep is not None and base.rules == "kilombo":
        time_step = float(k.timeStep)
    return base.model_copy(
        update=dict(
            time_step_s=time_step,
            robots=k.nBots if k.nBots is not None else base.robots,
            seed=k.randSeed if k.randSeed is not None else base.seed,
            motion=MotionConfig(**motion),
            comms=CommsConfig(**comms),
            contacts=ContactConfig(**contacts),
            formation=formation,
        )
    )


def _formation(k: KilomboFile, base: FormationConfig, where: str) -> FormationConfig:
    """Kilombo's placement of the file's formation ("random" unless it names one), its random
    box from displayWidth/displayHeight and distributePercent as distribution.c takes them."""
    kind = k.formation or "random"
    percent = DISTRIBUTE_PERCENT if k.distributePercent is None else k.distributePercent
    box = tuple(
        random_box(DISPLAY_SIDE_MM if side is None else side, percent)
        for side in (k.displayWidth, k.displayHeight)
    )
    if kind == "random" and min(box) < 1:
        raise ConfigError(
            f"{where}: formation 'random': distributePercent x displayWidth/displayHeight "
            f"gives a {box[0]} x {box[1]} mm box (each side must be at least 1 mm)"
        )
    placement = "station" if kind == "grid" else "kilombo"
    update = dict(kind=kind, placement=placement, box_mm=(max(box[0], 1), max(box[1], 1)))
    return FormationConfig(**{**base.model_dump(), **update, "poses": None})


def kilombo_settings(world: WorldConfig, duration_s: float | None = None) -> dict:
    """The kilombo.json simulation keys of a world (its resolved figures and time step), so
    that ``load_kilombo`` of them gives the same world under Kilombo's rules (a formation
    placed our way is written by its name: Kilombo, and the import, place it Kilombo's way)."""
    from sim_backend.world.motion import motion_figures

    figures = motion_figures(world.motion)
    step = resolve_rules(world).time_step_s
    settings = {
        "nBots": world.robots,
        "formation": world.formation.kind,
        "randSeed": world.seed,
        "timeStep": step if step is not None else 1.0 / TICKS_PER_SECOND,
        "commsRadius": world.comms.radius_mm,
        "msgSuccessRate": world.comms.msg_success,
        "distanceNoise": world.comms.distance_noise_mm,
        "distanceCoefficient": world.comms.distance_coefficient,
        "speed": figures["speed_mm_s"],
        "speedVariation": figures["speed_mm_s"] * figures["speed_spread"],
        "turnRate": figures["turn_deg_s"],
        "turnOffsetVariation": figures["offset_spread"],
        "turnSlopeVariation": figures["slope_spread"],
        "pushDisplacement": world.contacts.push_displacement,
        "useGrid": 1 if world.contacts.pair_pushes == 2 else 0,
        "displayWidth": world.formation.box_mm[0] * 5,  # x distributePercent 0.2: the box
        "displayHeight": world.formation.box_mm[1] * 5,
    }
    if duration_s is not None:
        settings["simulationTime"] = duration_s
    return settings

"""Importing a Kilombo ``kilombo.json`` as a world configuration.

The imported world runs under Kilombo's rules (``sim_backend.world.rules``, the ``kilombo``
preset) unless ours are asked for. Simulation keys map onto ``WorldConfig`` (nBots,
formation, randSeed, commsRadius, msgSuccessRate, distanceNoise, distanceCoefficient, speed,
speedVariation, turnRate, turnOffsetVariation, turnSlopeVariation, pushDisplacement, and
timeStep under Kilombo's rules); simulationTime becomes the trial's duration; under our
rules timeStep is kept as information, as are stateFileName and stateFileSteps.
Display-only keys are accepted and ignored; any other key is an error naming it.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from pathlib import Path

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
from sim_backend.world.rules import apply_preset, resolve_rules

DISPLAY_KEYS = frozenset(
    {
        "GUI", "showComms", "showCommsRadius", "showHistory", "histLength", "storeHistory",
        "stepsPerFrame", "screenshotPeriod", "imageName", "fullscreen", "displayWidth",
        "displayHeight", "displayWidthPercent", "displayHeightPercent", "colorscheme",
        "bot_name", "finalImage",
    }
)  # fmt: skip
FORMATIONS = {
    "random": "random",
    "line": "line",
    "pile": "pile",
    "circle": "circle",
    "grid": "grid",
}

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


def load_kilombo(
    path: str | Path, base: WorldConfig | None = None, rules: str = "kilombo"
) -> KilomboImport:
    """Read a kilombo.json onto ``base`` (default: the thesis world) under Kilombo's rules,
    or under ours with ``rules="station"`` (``base``'s own)."""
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
    return KilomboImport(
        world=_to_world(parsed, world),
        duration_s=None if parsed.simulationTime is None else float(parsed.simulationTime),
        time_step_s=None if parsed.timeStep is None else float(parsed.timeStep),
        state_file=parsed.stateFileName,
        state_file_steps=parsed.stateFileSteps,
        ignored_keys=tuple(sorted(set(data) & DISPLAY_KEYS)),
    )


def _to_world(k: KilomboFile, base: WorldConfig) -> WorldConfig:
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
    formation = base.formation.model_dump()
    if k.formation is not None:
        formation["kind"] = FORMATIONS[k.formation]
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
            formation=FormationConfig(**formation),
        )
    )


def kilombo_settings(world: WorldConfig, duration_s: float | None = None) -> dict:
    """The kilombo.json simulation keys of a world (its resolved figures and time step), so
    that ``load_kilombo`` of them gives the same world under Kilombo's rules."""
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
    }
    if duration_s is not None:
        settings["simulationTime"] = duration_s
    return settings

"""Trial specifications: one TOML file that says what a trial does, on any backend.

A spec names the program, the robots, the light field, how long to observe and how often to
sample, where simulated robots start, what to broadcast at the start and at the end, the
simulator's disturbances, the success rule and the seed::

    program = "s-cpvm"
    duration_s = 120
    sample_hz = 10
    seed = 1

    [robots]
    count = 30                     # or uids = [1, 2, 3], or roster = "roster.toml"

    [arena]                        # the arena's size (default: the thesis whiteboard)
    width_mm = 1113
    height_mm = 889

    [field]
    kind = "parabolic"             # "rastrigin", or "image" with image = "map.png"

    [placement]                    # the simulator's start; real robots start where they are
    kind = "random"                # grid, line, pile, circle, or explicit (poses = [[x, y, deg]])

    [[start]]
    command = "run"
    duration_s = 1.0

    [[end]]
    command = "pause"
    duration_s = 2.0

    [sim]
    distance_noise_mm = 0.0
    msg_success = 1.0

Every key is checked: a wrong key or value is one error naming the file and the key.
Relative paths (a roster, a light map) are taken relative to the spec file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import ConfigDict, Field, ValidationError, field_validator, model_validator

from ohc_protocol.files import describe_problems, load_toml_file, validate_file
from ohc_protocol.strict import StrictModel
from sim_backend.world.config import ArenaConfig, EventConfig, RosenbrockConfig
from station.errors import StationError

WHAT = "trial spec"
NEAR_MIN_MM = 66.0  # two body diameters, as the robot-level study counts successes near the minimum

CommandName = Literal["run", "pause", "wakeup", "sleep", "reset", "voltage", "charge"]


class TrialSpecError(StationError):
    """A trial spec file that cannot be read, or a key or value in it that is wrong."""


class CommandStep(StrictModel):
    """One robot command broadcast for ``duration_s`` lab seconds (0: sent once, then stopped)."""

    command: CommandName
    duration_s: float = Field(1.0, ge=0, le=3600)


class RobotsSpec(StrictModel):
    """Which robots: a count, explicit uids, or a roster file (the tags as stuck on the robots)."""

    count: int | None = Field(None, ge=1, le=10_000)
    uids: tuple[int, ...] | None = None
    roster: str | None = None

    @model_validator(mode="after")
    def _one_way(self) -> RobotsSpec:
        given = [name for name in ("count", "uids", "roster") if getattr(self, name) is not None]
        if len(given) > 1:
            raise ValueError(f"give one of count, uids or roster, not {' and '.join(given)}")
        if self.uids is not None:
            if not self.uids:
                raise ValueError("uids: at least one robot")
            if len(set(self.uids)) != len(self.uids):
                raise ValueError("uids: each uid once")
            if not all(0 <= uid <= 0xFFFF for uid in self.uids):
                raise ValueError("uids: each must be 0..65535")
        return self


class FieldSpec(StrictModel):
    """The light field: a built-in kind (moving and appearing wells, ``events``; Rosenbrock's
    valley, ``rosenbrock``), or a grey-scale light map stretched over the arena."""

    kind: Literal["parabolic", "rastrigin", "image", "moving", "events", "rosenbrock"] = "parabolic"
    image: str | None = None
    events: tuple[EventConfig, ...] = Field((), description="moving, events: the wells")
    rosenbrock: RosenbrockConfig = RosenbrockConfig()
    image_scale: float = Field(1023.0 / 255.0, gt=0, description="light units per grey level")

    @model_validator(mode="after")
    def _image_needs_a_file(self) -> FieldSpec:
        if self.kind == "image" and not self.image:
            raise ValueError("kind 'image' needs image = 'light-map.png'")
        if self.kind != "image" and self.image:
            raise ValueError(f"image is only for kind 'image', not {self.kind!r}")
        return self


class PlacementSpec(StrictModel):
    """Where simulated robots start: a formation of the world (random without overlap, grid,
    line, pile, circle) or explicit poses [x_mm, y_mm, heading_deg]."""

    kind: Literal["random", "grid", "line", "pile", "circle", "explicit"] = "random"
    spacing_mm: float = Field(40.0, gt=0, description="centre spacing of a grid or a line")
    radius_mm: float | None = Field(None, gt=0, description="circle radius (default: fits)")
    poses: tuple[tuple[float, float, float], ...] | None = None

    @model_validator(mode="after")
    def _poses_for_explicit(self) -> PlacementSpec:
        if self.kind == "explicit" and not self.poses:
            raise ValueError("kind 'explicit' needs poses = [[x_mm, y_mm, heading_deg], ...]")
        if self.kind != "explicit" and self.poses:
            raise ValueError(f"poses are only for kind 'explicit', not {self.kind!r}")
        return self


class RobotMotionSpec(StrictModel):
    """One robot's motion as measured (``trial fit`` measures it from a real run's tracks):
    straight speed and pivot rates at its calibrated values; unset: the motion model's."""

    speed_mm_s: float | None = Field(None, gt=0, le=100, description="straight speed")
    left_deg_s: float | None = Field(None, gt=0, le=360, description="left (CCW) pivot rate")
    right_deg_s: float | None = Field(None, gt=0, le=360, description="right (CW) pivot rate")


class SimSpec(StrictModel):
    """The simulator's disturbances and the program's simulator options (the sim backend only);
    ``profiles``: a calibrated lab folder whose robots the matched trial simulates as measured
    (as ``--profiles``); ``robot_motion``: per uid, a robot's measured speed and pivot rates."""

    distance_noise_mm: float = Field(0.0, ge=0, description="sd of estimate_distance()")
    msg_success: float = Field(1.0, ge=0, le=1, description="chance a robot hears a neighbour")
    light_noise_sd: float = Field(0.0, ge=0, description="light sensor noise, light units")
    motion_preset: Literal["thesis", "kilobot"] = "thesis"
    profiles: str | None = Field(
        None, description="a lab folder (LAB/profiles/<uid>.json): robots as it measured them"
    )
    robot_motion: dict[int, RobotMotionSpec] = Field(
        default_factory=dict, description="uid -> its measured speed and pivot rates"
    )
    controller: dict[str, Any] = Field(
        default_factory=dict, description="options for the program's simulator controller"
    )


class SuccessSpec(StrictModel):
    """Success as the camera sees it: within ``radius_mm`` of the field's minimum and still
    (moved less than ``still_mm`` over ``still_s`` lab seconds)."""

    radius_mm: float = Field(NEAR_MIN_MM, gt=0)
    still_s: float = Field(10.0, gt=0)
    still_mm: float = Field(5.0, gt=0)


def _default_start() -> tuple[CommandStep, ...]:
    return (CommandStep(command="run", duration_s=1.0),)


def _default_end() -> tuple[CommandStep, ...]:
    return (CommandStep(command="pause", duration_s=2.0),)


class TrialSpec(StrictModel):
    """One trial: program, robots, field, placement, commands, disturbances, timing, seed."""

    model_config = ConfigDict(title="trial spec")  # and StrictModel's rules

    program: str = Field(
        min_length=1,
        description="a registered program (kilostation programs list), or an Intel-HEX file",
    )
    upload: bool = Field(True, description="upload the program before starting")
    duration_s: float = Field(gt=0, le=1e6, description="lab seconds observed after the start")
    sample_hz: float = Field(10.0, gt=0, le=100, description="trajectory samples per lab second")
    seed: int = Field(0, ge=0)
    robots: RobotsSpec = RobotsSpec()
    arena: ArenaConfig = ArenaConfig()
    field: FieldSpec = FieldSpec()
    placement: PlacementSpec = PlacementSpec()
    start: tuple[CommandStep, ...] = Field(default_factory=_default_start)
    end: tuple[CommandStep, ...] = Field(default_factory=_default_end)
    sim: SimSpec = SimSpec()
    success: SuccessSpec = SuccessSpec()

    @field_validator("start")
    @classmethod
    def _starts_robots(cls, steps: tuple[CommandStep, ...]) -> tuple[CommandStep, ...]:
        if not any(step.command == "run" for step in steps):
            raise ValueError("the start commands must include 'run'")
        return steps

    @model_validator(mode="after")
    def _explicit_poses_match(self) -> TrialSpec:
        poses = self.placement.poses
        count = self.robot_count
        if poses is not None and count is not None and len(poses) != count:
            raise ValueError(f"placement.poses: {len(poses)} poses for {count} robots")
        return self

    @property
    def robot_count(self) -> int | None:
        """How many robots the spec asks for, if it says (a roster file is read later)."""
        if self.robots.count is not None:
            return self.robots.count
        if self.robots.uids is not None:
            return len(self.robots.uids)
        if self.placement.poses is not None:
            return len(self.placement.poses)
        return None

    @property
    def sample_interval_s(self) -> float:
        """Lab seconds between two trajectory samples."""
        return 1.0 / self.sample_hz


def load_trial_spec(path: str | Path) -> TrialSpec:
    """A TrialSpec from a TOML file; relative paths in it are made relative to the file."""
    path = Path(path)
    data = load_toml_file(path, what=WHAT, error=TrialSpecError)
    return validate_file(
        TrialSpec, _relative_to(data, path.parent), path, what=WHAT, error=TrialSpecError
    )


def trial_spec_from_dict(data: dict[str, Any], source: str = "trial spec") -> TrialSpec:
    """A TrialSpec from plain data; every wrong key or value is named in one error."""
    try:
        return TrialSpec.model_validate(data)
    except ValidationError as error:
        raise TrialSpecError(f"{source}: {describe_problems(error)}") from None


def _relative_to(data: dict[str, Any], folder: Path) -> dict[str, Any]:
    """The spec's data with a relative roster and light-map path joined to ``folder``."""
    if not isinstance(data, dict):
        return data
    data = dict(data)
    program = data.get("program")
    hex_file = isinstance(program, str) and program.lower().endswith(".hex")
    if hex_file and not Path(program).is_absolute():
        data["program"] = str(folder / program)
    for section, key in (("robots", "roster"), ("field", "image"), ("sim", "profiles")):
        table = data.get(section)
        if isinstance(table, dict) and isinstance(table.get(key), str):
            value = Path(table[key])
            if not value.is_absolute():
                data[section] = {**table, key: str(folder / value)}
    return data

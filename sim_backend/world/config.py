"""World configuration: pydantic models (extra keys forbidden), loadable from TOML.

Units: millimetres, seconds at the interface, kilo_ticks (31 per second) inside the world.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, model_validator

from ohc_protocol.files import load_toml_file, validate_file
from ohc_protocol.kilolib import TICKS_PER_SECOND as TICKS_PER_SECOND  # kilolib's rate
from ohc_protocol.strict import StrictModel
from sim_backend.errors import SimError
from vision_tracker.layout import ARENA_HEIGHT_MM, ARENA_WIDTH_MM

BODY_DIAMETER_MM = 33.0
RuleChoice = Literal["station", "kilombo"]


class ConfigError(SimError):
    """A world configuration file or value is wrong (the message names the file and key)."""


Rectangle = tuple[float, float, float, float]


class ArenaConfig(StrictModel):
    """The walled arena, centred at the origin (the thesis whiteboard by default).

    ``obstacles``: walls inside the arena, each an axis-aligned rectangle
    (x_min_mm, y_min_mm, x_max_mm, y_max_mm); robots collide with them and a message whose
    straight path from sender to receiver crosses one is lost.
    """

    width_mm: float = Field(ARENA_WIDTH_MM, gt=0)
    height_mm: float = Field(ARENA_HEIGHT_MM, gt=0)
    walls: bool | None = Field(
        None, description="robots stay inside (default: the rules'; Kilombo's world has none)"
    )
    obstacles: tuple[Rectangle, ...] = Field(
        (), description="rectangles x_min_mm, y_min_mm, x_max_mm, y_max_mm inside the arena"
    )

    @model_validator(mode="after")
    def _obstacles_inside(self):
        """Each obstacle is a rectangle of positive size inside the arena."""
        half_w, half_h = self.width_mm / 2, self.height_mm / 2
        for k, (x0, y0, x1, y1) in enumerate(self.obstacles):
            if not (x0 < x1 and y0 < y1):
                raise ValueError(
                    f"obstacles[{k}]: ({x0:g}, {y0:g}, {x1:g}, {y1:g}) needs x_min < x_max and "
                    "y_min < y_max"
                )
            if x0 < -half_w or x1 > half_w or y0 < -half_h or y1 > half_h:
                raise ValueError(
                    f"obstacles[{k}]: ({x0:g}, {y0:g}, {x1:g}, {y1:g}) mm is outside the "
                    f"arena (x within +-{half_w:g}, y within +-{half_h:g})"
                )
        return self


KILOMBO_ONLY_FORMATIONS = ("rline", "random_pile", "ellipse")
Pose = tuple[float, float, float]


class FormationConfig(StrictModel):
    """Initial poses: a random, grid, line, pile or circle placement, or explicit ``poses``.

    ``placement``: ours (``"station"``: random is uniform without overlap over the arena,
    pile a settled heap, line and grid at ``spacing_mm``) or Kilombo's (``"kilombo"``: its
    random, line, rline, pile, random_pile, circle and ellipse as its source places them,
    overlaps included, random in a ``box_mm`` box around the origin; see
    ``sim_backend.world.kilombo_formation``). ``poses`` (x_mm, y_mm, theta_rad per robot,
    kind ``"poses"``) starts every run from the same poses, as Kilombo's bots file does.
    """

    kind: Literal[
        "random", "grid", "line", "pile", "circle", "rline", "random_pile", "ellipse", "poses"
    ] = "random"
    placement: Literal["station", "kilombo"] = "station"
    spacing_mm: float = Field(40.0, gt=0, description="centre spacing for grid and line")
    radius_mm: float | None = Field(None, gt=0, description="circle radius (default: fits)")
    box_mm: tuple[Annotated[int, Field(ge=1)], Annotated[int, Field(ge=1)]] = Field(
        (100, 100), description="Kilombo's random box, width and height in whole mm"
    )
    poses: tuple[Pose, ...] | None = Field(None, description="kind poses: one per robot")

    @model_validator(mode="after")
    def _consistent(self):
        """Kilombo-only kinds need Kilombo's placement; poses go with kind "poses"."""
        if self.kind in KILOMBO_ONLY_FORMATIONS and self.placement != "kilombo":
            raise ValueError(f'kind {self.kind!r} is Kilombo\'s: set placement = "kilombo"')
        if self.kind == "grid" and self.placement == "kilombo":
            raise ValueError('Kilombo has no grid formation: use placement = "station"')
        if (self.kind == "poses") != (self.poses is not None):
            raise ValueError('poses and kind = "poses" go together')
        return self


class MotionConfig(StrictModel):
    """Motor response curves: the preset's nominal figures with per-robot spread.

    A motor value v has effect e = (v - offset) / slope and moves the robot only while
    band_low <= e <= band_high; at e = 1 a pivot turns at ``turn_deg_s`` and a straight pair
    drives at ``speed_mm_s``. Unset fields take the preset's values. ``model`` chooses the
    rules that turn motor values into motion (default: the world's rules): ours, or
    Kilombo's (its own response form, straight speed whatever the values, a mirrored pivot).
    """

    preset: Literal["thesis", "kilobot"] = "thesis"
    model: RuleChoice | None = None
    speed_mm_s: float | None = Field(None, ge=0)
    turn_deg_s: float | None = Field(None, ge=0)
    speed_spread: float | None = Field(None, ge=0, description="relative sd of speed per robot")
    turn_spread: float | None = Field(None, ge=0, description="relative sd of pivot rates")
    spread_shape: Literal["normal", "uniform"] = Field(
        "normal",
        description="uniform: each robot's speed and pivot-rate factors uniform in "
        "[1 - spread, 1 + spread] (speed_spread, turn_spread) instead of normal",
    )
    offset_spread: float | None = Field(None, ge=0, description="sd of the motor offset (units)")
    slope_spread: float | None = Field(None, ge=0, description="relative sd of the motor slope")
    drift_deg_s: float | None = Field(
        None, ge=0, description="sd of the heading drift going straight"
    )
    pivot_radius_mm: float | None = Field(
        None, ge=0, description="centre to the pivot leg (default: 16.5 ours, 17 Kilombo's)"
    )
    leg_angle_deg: float = Field(125.5, ge=0, le=180, description="heading to rear leg angle")


Point = tuple[float, float]
FieldKind = Literal["parabolic", "rastrigin", "image", "moving", "events", "rosenbrock"]


class EventConfig(StrictModel):
    """An event: a parabolic well, (d^2) / 1000 light units at d mm from its centre, present
    from ``appear_s`` until ``die_s``. Its centre starts at ``path_mm``'s first point when it
    appears and moves along the path at ``speed_mm_s``; at the end it stays (``loop``: it
    goes on from the first point again, the path closed)."""

    path_mm: tuple[Point, ...] = Field(((0.0, 0.0),), min_length=1)
    speed_mm_s: float = Field(0.0, ge=0)
    loop: bool = False
    appear_s: float = Field(0.0, ge=0)
    die_s: float | None = Field(None, gt=0, description="default: never")

    @model_validator(mode="after")
    def _dies_after_it_appears(self):
        """An event dies after it appears."""
        if self.die_s is not None and self.die_s <= self.appear_s:
            raise ValueError(f"die_s ({self.die_s:g}) must be after appear_s ({self.appear_s:g})")
        return self


# --field moving without events: one well crossing the arena at 1 mm/s, and back.
DEFAULT_MOVING = (
    EventConfig(path_mm=((-300.0, -150.0), (300.0, 150.0)), speed_mm_s=1.0, loop=True),
)
# --field events without events: a first fire that dies at 250 s, a second appearing at 150 s.
DEFAULT_EVENTS = (
    EventConfig(path_mm=((-250.0, 0.0),), die_s=250.0),
    EventConfig(path_mm=((250.0, 100.0),), appear_s=150.0),
)


class RosenbrockConfig(StrictModel):
    """Rosenbrock's valley over the arena: gain x ((a - u)^2 + b (v - u^2)^2) light units with
    u = x / unit_mm, v = y / unit_mm; its minimum is at (a, a^2) x unit_mm."""

    a: float = 1.0
    b: float = Field(10.0, gt=0)
    unit_mm: float = Field(200.0, gt=0)
    gain: float = Field(1.0, gt=0)


class LightConfig(StrictModel):
    """The light field and how a robot reads it.

    ``moving`` and ``events`` are wells that move, appear and die (``events``; default
    ``DEFAULT_MOVING`` or ``DEFAULT_EVENTS``); the field is the lowest active well (1023 where
    none is); ``rosenbrock`` is the valley of ``rosenbrock``'s parameters.
    """

    field: FieldKind = "parabolic"
    events: tuple[EventConfig, ...] = Field((), description="moving/events: the wells")
    rosenbrock: RosenbrockConfig = RosenbrockConfig()
    image_path: str | None = None
    image_scale: float = Field(1023.0 / 255.0, gt=0, description="light units per grey level")
    sensor_offset_mm: float = Field(0.0, description="sensor ahead of the centre")
    noise_sd: float = Field(0.0, ge=0, description="Gaussian sensor noise, light units")


class CommsConfig(StrictModel):
    """Infrared messages: range, per-reception loss, distance measurement noise.

    ``comm_model``: ``"disc"`` (default) receives every message sent from within
    ``radius_mm``, each with probability ``msg_success``; ``"measured"`` follows a
    measurement on 25 real Kilobots on a 5 cm grid: reception falls with the centre distance
    (about 0.96 at 50 mm, 0.92 at 100 mm, 0.78 at 141 mm, none past 160 mm; ``radius_mm`` is
    not used), times ``msg_success``, and the distance estimate saturates near 100 mm as
    kilolib's calibration tables do (``sim_backend.world.comms``). ``period_ticks``,
    ``distance_estimate`` and ``delivery`` default to the world's rules.
    """

    radius_mm: float = Field(70.0, gt=0)
    msg_success: float = Field(1.0, ge=0, le=1)
    distance_noise_mm: float = Field(0.0, ge=0)
    distance_coefficient: float = Field(1.0, gt=0)
    period_ticks: int | None = Field(
        None, ge=1, description="ticks between a robot's transmit slots (16 ours, 15 Kilombo's)"
    )
    inbox_size: int = Field(8, ge=1, le=64, description="messages a robot can take per step")
    comm_model: Literal["disc", "measured"] = "disc"
    distance_estimate: RuleChoice | None = Field(
        None, description="ours: never below 33 mm; Kilombo's: floored at 0, an 8-bit value"
    )
    delivery: RuleChoice | None = Field(
        None, description="ours: CRC checked, inbox_size per step; Kilombo's: unchecked, all"
    )


class ContactConfig(StrictModel):
    """Body contacts: ours resolve every overlap each step (33 mm bodies); Kilombo's move each
    touching pair of its 34 mm bodies apart by 1 mm each, ``pair_pushes`` times per step
    (``model``, default: the rules')."""

    model: RuleChoice | None = None
    push_displacement: float = Field(
        1.0, ge=0, description="share of a stopped robot relative to a moving one in a contact"
    )
    iterations: int = Field(50, ge=1, le=500)
    pair_pushes: int = Field(
        2,
        ge=1,
        le=2,
        description="Kilombo's rule: pushes of a touching pair per step (2: its grid search, "
        "useGrid 1, its default, visits a pair from both robots; 1: all pairs, useGrid 0)",
    )


TimeStep = Annotated[float, Field(gt=0, le=1)] | Literal["tick"]


class WorldConfig(StrictModel):
    """Everything that defines a Kilobot world but the controller.

    ``rules`` names the model's rule set, ours (``"station"``) or Kilombo's (``"kilombo"``);
    every rule that differs is also a field of its own (``motion.model``, ``contacts.model``,
    ``arena.walls``, ``time_step_s``, ``comms.period_ticks``, ``comms.distance_estimate``,
    ``comms.delivery``) that, when set, overrides the rule set (see ``sim_backend.world.rules``).
    ``time_step_s``: ``"tick"`` runs every robot's loop once per kilo_tick (ours); seconds run
    it once per step of that length, with kilo_ticks = floor(t x 31) (Kilombo's, 0.02 s).
    """

    rules: RuleChoice = "station"
    time_step_s: TimeStep | None = None
    robots: int = Field(30, ge=1, le=10_000)
    arena: ArenaConfig = ArenaConfig()
    formation: FormationConfig = FormationConfig()
    motion: MotionConfig = MotionConfig()
    light: LightConfig = LightConfig()
    comms: CommsConfig = CommsConfig()
    contacts: ContactConfig = ContactConfig()
    seed: int = Field(0, ge=0, description="numpy takes no negative seeds")

    @model_validator(mode="after")
    def _events_inside(self):
        """Every point of an event's path is inside the arena."""
        half_w, half_h = self.arena.width_mm / 2, self.arena.height_mm / 2
        for k, event in enumerate(self.light.events):
            for x, y in event.path_mm:
                if abs(x) > half_w or abs(y) > half_h:
                    raise ValueError(
                        f"light.events[{k}].path_mm: ({x:g}, {y:g}) mm is outside the arena"
                    )
        return self

    @model_validator(mode="after")
    def _poses_per_robot(self):
        """Explicit start poses give one pose per robot."""
        poses = self.formation.poses
        if poses is not None and len(poses) != self.robots:
            raise ValueError(f"formation: {len(poses)} poses for {self.robots} robots")
        return self


def load_world_config(path: str | Path) -> WorldConfig:
    """A WorldConfig from a TOML file (its keys at top level or under [world]); a relative
    light.image_path is taken relative to the file's folder."""
    data = load_toml_file(path, what="world file", error=ConfigError)
    data = data.get("world", data)
    light = data.get("light") if isinstance(data, dict) else None
    if isinstance(light, dict) and isinstance(light.get("image_path"), str):
        image = Path(light["image_path"])
        if not image.is_absolute():
            data = {**data, "light": {**light, "image_path": str(Path(path).parent / image)}}
    return validate_file(WorldConfig, data, path, what="world file", error=ConfigError)

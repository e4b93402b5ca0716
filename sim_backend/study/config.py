"""Configuration of the swarm study: algorithms, conditions, sizes, duration, field, seed."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator

from sim_backend.controllers.pvm import DEFAULT_WEIGHTS, THESIS_ALGORITHMS, Algorithm
from sim_backend.world.config import TICKS_PER_SECOND, WorldConfig
from sim_backend.world.rules import PresetName

FIELD_DURATION_S = {
    "parabolic": 500.0,
    "rastrigin": 1500.0,
    "moving": 500.0,
    "events": 500.0,
    "rosenbrock": 1500.0,
}
STUDY_FIELDS = tuple(FIELD_DURATION_S)
NEAR_MIN_MM = 66.0  # two body diameters


class Condition(BaseModel):
    """One communication condition: distance noise (mm sd) and per-reception success."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    distance_noise: float = Field(ge=0)
    msg_success: float = Field(ge=0, le=1)

    @property
    def label(self) -> str:
        """A short label, e.g. ``noise 10 mm, success 0.8``."""
        return f"noise {self.distance_noise:g} mm, success {self.msg_success:g}"


HEADLINE_CONDITIONS = (
    Condition(distance_noise=0, msg_success=1.0),
    Condition(distance_noise=10, msg_success=1.0),
    Condition(distance_noise=0, msg_success=0.8),
    Condition(distance_noise=10, msg_success=0.8),
)


class StudyConfig(BaseModel):
    """The thesis's robot-level study (defaults: its 4 algorithms x 4 conditions x 100 runs;
    RW-PVM when ``algorithms`` names it, as ``swarm-study --algorithms`` does).

    Each condition's world is ``world`` (e.g. a TOML or kilombo.json file's) under
    ``preset`` (None: the world's own rules and figures) with the study's robots, seed and
    field and the condition's distance noise and message success.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    algorithms: tuple[Algorithm, ...] = THESIS_ALGORITHMS  # type: ignore[assignment]
    programs: tuple[str, ...] = Field(
        (), description="C programs (source files) run by the native runtime, as more entries"
    )
    conditions: tuple[Condition, ...] = HEADLINE_CONDITIONS
    field: Literal["parabolic", "rastrigin", "moving", "events", "rosenbrock"] = "parabolic"
    robots: int = Field(30, ge=1, le=10_000)
    runs: int = Field(100, ge=1)
    samples: int = Field(101, ge=2, description="samples per run, evenly spaced in ticks")
    duration_s: float | None = Field(
        None,
        gt=0,
        description="default: 500 s parabolic, moving, events; 1500 s Rastrigin, Rosenbrock",
    )
    seed: int = Field(0, ge=0, description="numpy takes no negative seeds")
    preset: PresetName | None = "thesis"
    world: WorldConfig = WorldConfig()  # the rest of each condition's world (arena, comms, ...)
    transmitters: Literal["all", "uid0"] = "all"
    classify: Literal["tick", "step"] = "tick"
    count: Literal["loops", "ticks"] = "loops"
    rw_weights: tuple[
        Annotated[float, Field(ge=0)], Annotated[float, Field(ge=0)], Annotated[float, Field(ge=0)]
    ] = Field(DEFAULT_WEIGHTS, description="RW-PVM's weights: momentum, cognitive, social")
    chunk_runs: int = Field(25, ge=1, description="runs per chunk (results do not depend on it)")

    @field_validator("rw_weights")
    @classmethod
    def _weights_sum(cls, weights: tuple[float, float, float]) -> tuple[float, float, float]:
        if sum(weights) <= 0:
            raise ValueError("the weights must not all be 0")
        return weights

    @field_validator("duration_s")
    @classmethod
    def _holds_the_samples(cls, duration_s: float | None, info: ValidationInfo) -> float | None:
        samples = info.data.get("samples")
        if duration_s is not None and samples is not None:
            shortest = (samples - 1) / TICKS_PER_SECOND
            if round(duration_s * TICKS_PER_SECOND) < samples - 1:
                raise ValueError(
                    f"must be at least {shortest:.2f} s: {samples} samples need "
                    f"{samples - 1} ticks ({TICKS_PER_SECOND} per second)"
                )
        return duration_s

    @property
    def entries(self) -> tuple[str, ...]:
        """What the study compares: the algorithms, then the C programs (by file path)."""
        return (*self.algorithms, *self.programs)

    @property
    def duration(self) -> float:
        """The duration in seconds."""
        return self.duration_s if self.duration_s is not None else FIELD_DURATION_S[self.field]

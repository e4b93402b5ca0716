"""The particle study's configuration: which scenarios, how many runs, which coefficients."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from ohc_protocol.files import load_toml_file
from sim_backend.errors import SimError
from sim_backend.pso.functions import FUNCTION_NAMES, FunctionName, SettingName
from sim_backend.pso.params import InertiaSchedule, MemoryMode, SwarmParams

AlgorithmName = Literal["pso", "npso"]
ALGORITHM_NAMES: tuple[AlgorithmName, ...] = ("pso", "npso")

# The noise levels of the thesis, per function (sigma on sqrt(fitness)).
THESIS_NOISE_LEVELS: dict[str, tuple[float, ...]] = {
    "sphere": (0.0, 0.1, 0.25, 0.5),
    "rastrigin": (0.0, 0.5, 1.0, 1.5),
    "rosenbrock": (0.0, 0.1, 0.25, 0.5),
}


class StudyConfig(BaseModel):
    """Everything that determines a particle study's results (with the seed)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    functions: tuple[FunctionName, ...] = FUNCTION_NAMES
    algorithms: tuple[AlgorithmName, ...] = ALGORITHM_NAMES
    noise: dict[FunctionName, tuple[float, ...]] = Field(
        default_factory=lambda: dict(THESIS_NOISE_LEVELS)
    )
    setting: SettingName = "arena"
    dims: int = Field(2, ge=1)
    particles: int = Field(30, ge=2)
    iterations: int = Field(100, ge=1)
    runs: int = Field(100, ge=1)
    seed: int = Field(0, ge=0)
    inertia: float = 0.5
    cognitive: float = 2.0
    social: float = 1.0
    schedule: InertiaSchedule = "constant"
    inertia_start: float = 0.9
    inertia_end: float = 0.4
    memory: MemoryMode = "reevaluate"
    chunk_runs: int = Field(25, ge=1, description="runs per independently seeded chunk")

    @model_validator(mode="after")
    def _check(self) -> StudyConfig:
        if not self.functions:
            raise ValueError("functions: choose at least one")
        if not self.algorithms:
            raise ValueError("algorithms: choose at least one")
        for function in self.functions:
            levels = self.noise.get(function)
            if not levels:
                raise ValueError(f"noise: no noise levels given for {function}")
            if any(level < 0 for level in levels):
                raise ValueError(f"noise.{function}: a noise level must be >= 0, got {levels}")
        if self.setting == "arena" and self.dims != 2:
            raise ValueError(f"dims: the arena setting is 2-dimensional, got {self.dims}")
        return self

    def swarm_params(self, sigma: float) -> SwarmParams:
        """The PSO coefficients of this study at one noise level."""
        return SwarmParams(
            particles=self.particles,
            iterations=self.iterations,
            inertia=self.inertia,
            cognitive=self.cognitive,
            social=self.social,
            schedule=self.schedule,
            inertia_start=self.inertia_start,
            inertia_end=self.inertia_end,
            sigma=sigma,
            memory=self.memory,
        )


def load_study_config(path: str | Path) -> dict:
    """The keys of a study TOML file (validated later, together with command-line overrides)."""
    return load_toml_file(path, what="study configuration", error=SimError)

"""The PSO coefficients shared by canonical and neighbourhood PSO."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

MemoryMode = Literal["reevaluate", "cache"]
InertiaSchedule = Literal["constant", "linear"]


@dataclass(frozen=True)
class SwarmParams:
    """Swarm size, length and coefficients of one PSO run (the thesis values by default).

    ``memory`` says how stored bests are compared: "reevaluate" reads them afresh with new
    noise at every comparison (the thesis), "cache" keeps the reading taken when stored.
    """

    particles: int = 30
    iterations: int = 100
    inertia: float = 0.5
    cognitive: float = 2.0  # C1, pull towards the personal best
    social: float = 1.0  # C2, pull towards the global or neighbourhood best
    schedule: InertiaSchedule = "constant"
    inertia_start: float = 0.9  # linear schedule: w at the first iteration
    inertia_end: float = 0.4  # linear schedule: w at the last iteration
    sigma: float = 0.0  # measurement noise on sqrt(fitness)
    memory: MemoryMode = "reevaluate"

    def inertia_at(self, iteration: int) -> float:
        """Inertia weight at iteration 1..iterations."""
        if self.schedule == "constant" or self.iterations <= 1:
            return self.inertia
        fraction = (iteration - 1) / (self.iterations - 1)
        return self.inertia_start + (self.inertia_end - self.inertia_start) * fraction


@dataclass(frozen=True)
class SwarmTrace:
    """What one batch of runs left: the final reported best and its true fitness over time."""

    final_best: np.ndarray  # (runs, d) search units
    progression: np.ndarray  # (runs, iterations + 1) true fitness of the reported best
    evaluations: int  # problem evaluations of particle positions, over all runs

"""A batch of parameter draws simulated at once: one batched world, one run per draw.

The world is the matched trial's ensemble (``trials.ensemble``: the real run's start, the
spec's program, the lab's profiles, the robots' measured motion); each run then gets its
draw's light noise (every robot), share heard and distance noise (the robots without a
measured message model: a measured robot hears by its curve).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from sim_backend.programs import ProgramRegistry
from sim_backend.world import packing as pk
from sim_backend.world.world import World
from station.procedures.fitting.priors import PARAMETERS
from station.procedures.trials.ensemble import StartPoses, ensemble_world, run_ensemble
from station.procedures.trials.spec import TrialSpec

if TYPE_CHECKING:
    from calibration.profiles import RobotProfile

SENSES = {
    "light_noise_sd": pk.S_LIGHT_NOISE,
    "msg_success": pk.S_P_SUCCESS,
    "distance_noise_mm": pk.S_DIST_NOISE,
}
EVERY_ROBOT = {"light_noise_sd"}  # the others only for robots without a measured curve


def set_draws(world: World, theta: np.ndarray, parameters=PARAMETERS) -> None:
    """Each run's senses from its draw (runs, parameters)."""
    own_curve = world.senses[0, :, pk.S_CURVE] > 0
    for k, parameter in enumerate(parameters):
        column = SENSES[parameter.key]
        robots = slice(None) if parameter.key in EVERY_ROBOT else ~own_curve
        world.senses[:, robots, column] = theta[:, k, None]


@dataclass(frozen=True)
class Batch:
    """What a batch needs besides its draws: the trial, its start, its end and sample step."""

    spec: TrialSpec
    start: StartPoses
    registry: ProgramRegistry
    profiles: Mapping[int, RobotProfile] | None
    end_t_s: float
    every_ticks: int


def simulate_batch(
    batch: Batch,
    theta: np.ndarray,
    seed: int,
    progress: Callable[[float], None] | None = None,
    stop: Callable[[], bool] | None = None,
) -> pd.DataFrame:
    """The trajectory table of one run per draw (run k: draw k), from seed ``seed``; ``stop``
    and ``progress`` as ``run_ensemble``'s."""
    spec = batch.spec.model_copy(update={"seed": seed})
    world = ensemble_world(spec, batch.start, len(theta), batch.registry, batch.profiles)
    set_draws(world, theta)
    return run_ensemble(world, batch.end_t_s, batch.every_ticks, stop=stop, progress=progress)

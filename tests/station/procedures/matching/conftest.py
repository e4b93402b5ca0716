"""Simulated trials for the matching tests: one start formation, an ensemble of PVM-family
runs from it, and "real" runs drawn from the same world (optionally with a broken robot)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from sim_backend.controllers.pvm import SUCCEEDED, PVMConfig, PVMController
from sim_backend.world import motion as world_motion
from sim_backend.world.config import TICKS_PER_SECOND, WorldConfig
from sim_backend.world.formation import initial_poses
from sim_backend.world.light import parabolic
from sim_backend.world.rng import setup_generator
from sim_backend.world.trajectory import iter_samples, trajectory_rows
from sim_backend.world.world import World
from station.procedures.matching import MatchContext

ROBOTS = 15
DURATION_S = 200.0
SAMPLE_EVERY = 3  # ticks: about 10 samples per second
ALGORITHM = "cs-cpvm"
CONFIG = WorldConfig(robots=ROBOTS, seed=3)


def start_poses() -> np.ndarray:
    """The trial's start formation (robots, 3), as a camera's first poses would give it."""
    return initial_poses(
        setup_generator(CONFIG.seed, 10_000), ROBOTS, CONFIG.arena, CONFIG.formation, 33.0
    )


def simulate(
    runs: int,
    first_run: int,
    broken: dict[int, float] | None = None,
    duration_s: float = DURATION_S,
    sample_every: int = SAMPLE_EVERY,
) -> pd.DataFrame:
    """Trajectories of ``runs`` runs from the start formation. ``broken`` maps a run (index
    in this batch) to a factor on the straight speed and pivot rates of the robot that starts
    farthest from the minimum (0: dead motors, 0.5: half speed)."""
    world = World(CONFIG, runs=runs, poses=start_poses(), first_run=first_run)
    columns = [world_motion.SPEED, world_motion.TURN_L, world_motion.TURN_R]
    for run, factor in (broken or {}).items():
        world.profiles[run, farthest_robot(), columns] *= factor
    world.attach(PVMController(PVMConfig(algorithm=ALGORITHM)))
    ticks = int(round(duration_s * TICKS_PER_SECOND))
    samples = [trajectory_rows(s, world.uid) for s in iter_samples(world, ticks, sample_every)]
    return pd.concat(samples, ignore_index=True)


def context() -> MatchContext:
    """The trial's facts as the thesis preset assumes them (7 mm/s, 180 degrees in 256 ticks)."""
    return MatchContext(
        field=parabolic,
        minimum_mm=(0.0, 0.0),
        success_radius_mm=50.0,
        assumed_speed_mm_s=7.0,
        assumed_pivot_deg_s=180.0 * TICKS_PER_SECOND / 256.0,
        success_state=SUCCEEDED,
    )


def farthest_robot() -> int:
    """The robot that starts farthest from the field's minimum (its uid = its index)."""
    poses = start_poses()
    return int(np.argmax(np.hypot(poses[:, 0], poses[:, 1])))


MEMBERS = 25  # runs 0..24 behave
FAULTS = {25: 0.0, 26: 0.5, 27: 0.25}  # runs with a broken robot: dead, half, quarter speed


@pytest.fixture(scope="session")
def pool() -> pd.DataFrame:
    """28 simulated runs of the trial in one batch: runs 0..24 as the simulator runs them,
    runs 25 to 27 with the farthest robot broken (FAULTS)."""
    return simulate(MEMBERS + len(FAULTS), 0, broken=FAULTS)


@pytest.fixture(scope="session")
def ensemble(pool) -> pd.DataFrame:
    """The ensemble: runs 1..24 of the pool (run 0 is a "real" run that behaves)."""
    return pool[pool["run"].between(1, MEMBERS - 1)]


def as_real(table: pd.DataFrame, run: int) -> pd.DataFrame:
    """One run of a table as a real run (run label 0)."""
    return table[table["run"] == run].assign(run=0)

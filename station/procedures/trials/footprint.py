"""How much memory a trial and a matched trial hold at their peak, from the shapes they
allocate, so that ``sim run``, ``trial match`` and ``demo`` refuse, before any work, a size
that would not fit: the batched World (``World._allocate``'s arrays per robot and run), the
ensemble's sample arrays and trajectory table (``run_ensemble``'s columns) and a trial's
trajectory table (``TrajectoryWriter``'s columns, joined at the end and read back to match)."""

from __future__ import annotations

from dataclasses import dataclass

from ohc_protocol.kilolib import TICKS_PER_SECOND
from sim_backend.executors.footprint import Footprint
from sim_backend.study.footprint import world_robot_bytes
from sim_backend.world.config import WorldConfig
from sim_backend.world.rules import resolve_rules
from station.procedures.trials.backends import sim_world_config
from station.procedures.trials.spec import TrialSpec
from station.procedures.trials.trajectory import row_bytes

# run_ensemble's arrays per sample, run and robot: x, y, theta (float64), state (int8),
# light (int16); and its table's row: run, t_s, tick, uid (int64), x, y, theta, state, light.
SAMPLE_CELL_BYTES = 3 * 8 + 1 + 2
ENSEMBLE_ROW_BYTES = 7 * 8 + 1 + 2
# Besides the table, its copy as Arrow while it is written, or the comparison's cubes of it
# (x, y, theta, state per run, time and robot, and the rows' indices into them).
ENSEMBLE_COPIES = 2
# A trial's table is held once as it is joined from its segments, and again (as Arrow and as
# pandas) when a match reads it back.
TRIAL_COPIES = 2


@dataclass(frozen=True)
class TrialShape:
    """What sizes a trial's memory: its robots, samples, and each robot's arrays in a World."""

    robots: int
    samples: int
    robot_bytes: int


def trial_shape(spec: TrialSpec, base: WorldConfig | None = None) -> TrialShape:
    """The spec's robots (its count, uids, poses or roster; else the world's), its samples
    (one every sample interval over the duration, and the first and the one at RUN) and a
    robot's World arrays under the spec's rules."""
    config = sim_world_config(spec, base)
    samples = int(spec.duration_s * spec.sample_hz) + 2
    return TrialShape(config.robots, samples, world_robot_bytes(resolve_rules(config).inbox_size))


def trial_footprint(shape: TrialShape) -> Footprint:
    """One trial on the simulator: its World of one run, and its trajectory table (every
    column a trajectory can have)."""
    return Footprint(
        working=shape.robots * shape.robot_bytes,
        kept=TRIAL_COPIES * shape.samples * shape.robots * row_bytes(),
    )


def ensemble_samples(end_t_s: float, every_ticks: int) -> int:
    """The samples ``run_ensemble`` takes to ``end_t_s``: every ``every_ticks`` ticks and at
    the end."""
    total = max(1, int(round(end_t_s * TICKS_PER_SECOND)))
    return -(-total // every_ticks) + 1


def ensemble_footprint(runs: int, robots: int, samples: int, robot_bytes: int) -> Footprint:
    """``runs`` simulated runs of ``robots`` in one World, sampled ``samples`` times: the
    World and the sample arrays while it runs, then the table and its copies."""
    cells = runs * samples * robots
    world = runs * robots * robot_bytes
    return Footprint(
        working=world + max(SAMPLE_CELL_BYTES, ENSEMBLE_COPIES * ENSEMBLE_ROW_BYTES) * cells,
        kept=ENSEMBLE_ROW_BYTES * cells,
    )


def matched_footprint(shape: TrialShape, runs: int, every_ticks: int, end_t_s: float) -> Footprint:
    """A matched trial: the real run's table (kept, and read back), then the ensemble of
    ``runs`` to ``end_t_s`` sampled every ``every_ticks`` ticks."""
    samples = ensemble_samples(end_t_s, every_ticks)
    ensemble = ensemble_footprint(runs, shape.robots, samples, shape.robot_bytes)
    real = trial_footprint(shape)
    return Footprint(working=max(real.working, ensemble.working), kept=real.kept + ensemble.kept)


def kept_run_shape(spec: TrialSpec, table) -> TrialShape:
    """The shape of a kept real run (its trajectory ``table``): its robots and samples, each
    robot's World arrays under the spec's rules."""
    config = sim_world_config(spec)
    return TrialShape(
        int(table["uid"].nunique()),
        int(table["t_s"].nunique()),
        world_robot_bytes(resolve_rules(config).inbox_size),
    )

"""The simulated side of a matched trial: the trial's program run N times from the real start.

``start_poses(table, arena)`` takes each robot's first tracked pose from a real run's
trajectory, settled so that no two bodies overlap (a camera's error lets touching robots
overlap by a millimetre or two). ``ensemble_world(spec, start, runs, registry)`` is one
``World`` of ``runs`` runs from those poses, batched in the world's kernels: the spec's
field, disturbances, motion preset and seed, the robots' own uids, and the controller of
the spec's program. Each run starts from the tracked poses as the camera knows them: moved
by a draw of its error (``START_SD_MM``, ``START_SD_DEG``), so that the ensemble spreads
as far as a real run's own start is uncertain (without it, a simulator without noise runs
its copies in lock step and holds no real run). With a lab's robot ``profiles`` (by uid, from
its calibration), the robots that have one move and hear as measured (their motor curves,
drift and calibrated values; their message model's reception, distance bias and spread
against distance, one message model per robot; the same in every run); the others as the
spec's motion preset and disturbances draw them; the robots of the spec's ``sim.robot_motion``
drive and pivot at the rates it gives (what ``trial fit`` measured of them).
``run_ensemble`` runs it to the real run's last sample and returns the trajectory table (DESIGN's columns; ``state`` is the program's state). The simulated programs
start at RUN (t = 0), as the real robots' do, from each robot's first tracked pose: a
matched trial records the poses just before RUN, so they start where the real robots did
(a run observed only from later starts its copies from a little down their paths).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from ohc_protocol.files import parse_json
from ohc_protocol.kilolib import TICKS_PER_SECOND
from sim_backend.programs import ProgramBundle, ProgramRegistry
from sim_backend.world.config import BODY_DIAMETER_MM, ArenaConfig
from sim_backend.world.formation import settle_positions
from sim_backend.world.world import World
from station.errors import StationError
from station.procedures.trials.backends import sim_world_config
from station.procedures.trials.runner import trial_program
from station.procedures.trials.spec import RobotMotionSpec, TrialSpec

if TYPE_CHECKING:
    from calibration.profiles import RobotProfile

START_SD_MM = 1.0  # how well a camera knows a robot's start: position (sd per axis) ...
START_SD_DEG = 2.0  # ... and heading, about an overhead camera's error on a Kilobot's tag
STATE_NAMES_KEY = "kilostation.state_names"  # the trajectory files' metadata (trajectory.py)
SUCCESS_STATE_NAME = "success"  # the state a program declares success in (the thesis programs)


class EnsembleError(StationError):
    """An ensemble that cannot be started: no robot tracked, no simulator controller."""


@dataclass(frozen=True)
class StartPoses:
    """Where the simulated runs start: robots ``uid`` at ``poses`` (robots, 3: x_mm, y_mm,
    theta_rad), first tracked at ``t_s`` (s from RUN; <= 0 when seen before RUN), each
    settled at most ``settled_mm`` from where it was seen; ``missing``: robots of the real
    run never tracked (left out of the match)."""

    t_s: float
    uid: np.ndarray
    poses: np.ndarray
    settled_mm: float
    missing: tuple[int, ...]


def start_poses(table: pd.DataFrame, arena: ArenaConfig) -> StartPoses:
    """Each robot's first tracked pose in a real run's trajectory table, settled apart."""
    known = table[np.isfinite(table[["x_mm", "y_mm", "theta_rad"]].to_numpy()).all(axis=1)]
    everyone = np.unique(table["uid"].to_numpy())
    if known.empty:
        raise EnsembleError("the real run tracked no robot: nothing to start the simulation from")
    first = known.sort_values("t_s", kind="stable").groupby("uid", sort=True).first()
    seen = first[["x_mm", "y_mm"]].to_numpy()
    settled = settle_positions(seen, arena, BODY_DIAMETER_MM, "the robots' first tracked poses")
    poses = np.column_stack([settled, first["theta_rad"].to_numpy()])
    uid = first.index.to_numpy(dtype=np.int64)
    return StartPoses(
        t_s=float(known["t_s"].min()),
        uid=uid,
        poses=poses,
        settled_mm=float(np.hypot(*(settled - seen).T).max()),
        missing=tuple(int(u) for u in np.setdiff1d(everyone, uid)),
    )


def ensemble_world(
    spec: TrialSpec,
    start: StartPoses,
    runs: int,
    registry: ProgramRegistry,
    profiles: Mapping[int, RobotProfile] | None = None,
) -> World:
    """``runs`` simulated runs of the spec's program from ``start``, in one batched world;
    robots with a profile in ``profiles`` move as measured."""
    bundle = simulator_bundle(spec, registry)
    config = sim_world_config(spec).model_copy(update={"robots": len(start.uid)})
    poses = uncertain_starts(start.poses, runs, spec)
    world = World(config, runs=runs, poses=poses, uids=start.uid)
    if profiles:
        measure_robots(world, profiles, spec.seed)
    move_as_measured(world, spec.sim.robot_motion)
    world.attach(bundle.make_controller(**spec.sim.controller))
    return world


def measure_robots(world: World, profiles: Mapping[int, RobotProfile], seed: int) -> np.ndarray:
    """Give the world's robots that have a profile everything it measured, in every run: their
    motors (motor table and the calibrated values in effect) and, where it holds a message
    model, how they hear (reception, and their distance estimate's bias and spread, against
    distance: one message model per robot); returns the uids so made."""
    from calibration.sim_profiles import message_curve, profiled_swarm

    uids = world.uid[0]
    rows = np.flatnonzero(np.isin(uids, list(profiles)))
    if rows.size:
        swarm, truths = profiled_swarm(dict(profiles), uids[rows].tolist(), seed)
        world.profiles[:, rows] = truths.motor_table
        world.calibration[:, rows] = swarm.motor_values
        curves = {int(r): message_curve(profiles[int(uids[r])]) for r in rows}
        heard = [r for r, curve in curves.items() if curve is not None]
        world.hear_by_curves(np.array(heard, dtype=np.int64), [curves[r] for r in heard])
    return uids[rows].astype(np.int64)


def move_as_measured(world: World, motion: Mapping[int, RobotMotionSpec]) -> np.ndarray:
    """Scale the motors of the robots in ``motion`` (by uid) so that, in every run, they drive
    and pivot at the rates given (the spec's ``sim.robot_motion``); returns the uids so made."""
    from sim_backend.world import motion as columns
    from station.procedures.matching.model import rates_of

    uids = world.uid[0]
    rows = np.flatnonzero(np.isin(uids, list(motion)))
    if not rows.size:
        return uids[rows].astype(np.int64)
    speed, pivots = rates_of(world.profiles[:, rows], world.calibration[:, rows])
    for column, assumed, key in (
        (columns.SPEED, speed, "speed_mm_s"),
        (columns.TURN_L, pivots[..., 0], "left_deg_s"),
        (columns.TURN_R, pivots[..., 1], "right_deg_s"),
    ):
        wanted = np.array([getattr(motion[int(u)], key) or np.nan for u in uids[rows]], float)
        factor = np.divide(wanted, assumed, out=np.full(assumed.shape, np.nan), where=assumed > 0)
        world.profiles[:, rows, column] *= np.where(np.isfinite(factor), factor, 1.0)
    return uids[rows].astype(np.int64)


def uncertain_starts(poses: np.ndarray, runs: int, spec: TrialSpec) -> np.ndarray:
    """Per run, the start poses (runs, robots, 3) moved by a draw of the camera's error (from
    the spec's seed), settled apart again."""
    rng = np.random.default_rng([spec.seed, 0x57A27])
    noise = rng.standard_normal((runs, *poses.shape))
    noise *= (START_SD_MM, START_SD_MM, np.radians(START_SD_DEG))
    moved = poses[None] + noise
    for run in range(runs):  # once per run, before the world starts
        moved[run, :, :2] = settle_positions(
            moved[run, :, :2], spec.arena, BODY_DIAMETER_MM, "the robots' start poses"
        )
    return moved


def simulator_bundle(spec: TrialSpec, registry: ProgramRegistry) -> ProgramBundle:
    """The registered program the spec runs (its simulator controller); an image no program
    has is refused."""
    _, bundle = trial_program(spec, registry)
    if bundle is None:
        raise EnsembleError(
            f"program {spec.program}: its image is not a registered program, so there is no "
            "simulator controller to run the ensemble with (register it with --programs)"
        )
    return bundle


def sample_ticks(spec: TrialSpec, real_t_s: np.ndarray | None = None) -> int:
    """World ticks between two samples: the spec's sample rate, or the real run's own median
    interval (``real_t_s``: its sample times) when that is longer. The comparison's grid is
    no finer than the real run's samples, and every sample costs the batched world a call
    (a few milliseconds of its threads), so finer ones would only cost time."""
    ticks = TICKS_PER_SECOND / spec.sample_hz
    if real_t_s is not None:
        steps = np.diff(np.unique(np.asarray(real_t_s, dtype=float)))
        if steps.size:
            ticks = max(ticks, float(np.median(steps)) * TICKS_PER_SECOND)
    return max(1, int(round(ticks)))


def run_ensemble(
    world: World,
    end_t_s: float,
    every_ticks: int,
    *,
    stop: Callable[[], bool] | None = None,
    progress: Callable[[float], None] | None = None,
) -> pd.DataFrame:
    """Run ``world`` from RUN (t = 0) to ``end_t_s`` (s), sampling every ``every_ticks``
    ticks and at the end; the trajectory table of every run. ``stop()`` (polled every
    sample) ends it early with KeyboardInterrupt; ``progress(t_s)`` gets the time of every
    sample."""
    total = max(1, int(round(end_t_s * TICKS_PER_SECOND)))
    ticks = np.unique(np.append(np.arange(0, total, every_ticks), total))
    runs, robots = world.runs, world.robots
    shape = (len(ticks), runs, robots)
    x, y, theta = np.empty(shape), np.empty(shape), np.empty(shape)
    state, light = np.empty(shape, np.int8), np.empty(shape, np.int16)
    for k, tick in enumerate(ticks):  # one batched kernel call per sample, all runs at once
        if tick > world.tick:
            world.run(int(tick - world.tick))
        x[k], y[k], theta[k] = world.x, world.y, world.th
        state[k], light[k] = world.disp, world.light
        if progress is not None:
            progress(tick / TICKS_PER_SECOND)
        if stop is not None and stop():
            raise KeyboardInterrupt
    t_s = ticks / TICKS_PER_SECOND

    def column(values: np.ndarray) -> np.ndarray:  # (samples, runs, robots) -> run-major rows
        return np.ascontiguousarray(np.swapaxes(values, 0, 1)).reshape(-1)

    cells = (runs, len(ticks), robots)
    return pd.DataFrame(
        {
            "run": np.broadcast_to(np.arange(runs)[:, None, None], cells).reshape(-1),
            "t_s": np.broadcast_to(t_s[None, :, None], cells).reshape(-1),
            "tick": np.broadcast_to(ticks.astype(np.int64)[None, :, None], cells).reshape(-1),
            "uid": np.broadcast_to(world.uid[0].astype(np.int64), cells).reshape(-1),
            "x_mm": column(x),
            "y_mm": column(y),
            "theta_rad": column(theta),
            "state": column(state),
            "light": column(light),
        }
    )


def success_state(state_names: tuple[str, ...]) -> int | None:
    """The code of the state that declares success, if the program has one."""
    names = list(state_names)
    return names.index(SUCCESS_STATE_NAME) if SUCCESS_STATE_NAME in names else None


def write_table(table: pd.DataFrame, path: str | Path, state_names: tuple[str, ...]) -> Path:
    """A trajectory table to Parquet, its metadata naming the ``state`` codes (as trials do)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrow = pa.Table.from_pandas(table, preserve_index=False)
    meta = {**(arrow.schema.metadata or {}), STATE_NAMES_KEY.encode(): json.dumps(state_names)}
    pq.write_table(arrow.replace_schema_metadata(meta), path)
    return path


def read_state_names(path: str | Path) -> tuple[str, ...]:
    """What the ``state`` codes of a trajectory file mean (its metadata), or () if unsaid."""
    meta = pq.read_schema(path).metadata or {}
    raw = meta.get(STATE_NAMES_KEY.encode())
    if not raw:
        return ()
    return tuple(parse_json(raw, path, what="state names of trajectory file", error=EnsembleError))

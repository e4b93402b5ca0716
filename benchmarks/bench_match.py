"""The matched-trial comparison: its speed, and how often its headline is wrong.

``speed`` (the default): 50 simulated runs x 30 robots x 500 s at 10 samples/s (synthetic
Kilobot walks) against one real run, stage by stage, best of three; the wall and CPU time of
each stage and of ``compare`` as a whole, then one JSON line.

``verdicts``: the headline's error rates on simulated trials of CS-CPVM. Each pool is one
batched world of ``--runs`` ensemble runs plus "real" runs drawn from the same world: some as
the simulator runs them (a "disagree" is a false alarm), some with one robot (drawn at
random) broken: dead motors, at 50% and at 25% of its speed and pivot rates (the headline
must say "disagree" and the motion check must name that robot: the power), and a batch with
every light sensor reading with noise the simulator lacks (the headline must say
"disagree"). Each rate is printed with its 95% Wilson interval and trial count, then one
JSON line. ``--quick`` runs a small size (a minute or so).
"""

from __future__ import annotations

import argparse
import json
import math
import re
import time

import numpy as np
import pandas as pd

from station.procedures.matching.align import align
from station.procedures.matching.compare import compare
from station.procedures.matching.context import MatchContext, MatchSettings
from station.procedures.matching.envelope import compare_envelope
from station.procedures.matching.motion import compare_motion
from station.procedures.matching.swarm import compare_swarm
from station.procedures.matching.synthetic import add_noise, table, walk

FAULTS = {"dead": 0.0, "half": 0.5, "quarter": 0.25}
"""Broken-robot conditions: the factor on its straight speed and pivot rates."""

NULL_SHARE = 3
"""False-alarm trials per pool, as a multiple of ``--per-pool`` (the rate to be measured is
small, so it needs more trials for the same interval)."""

LIGHT_NOISE_SD = 2.5
"""The "real" light sensors' noise (light units) in the light-noise condition."""


def parabolic(x, y):
    """Kilombo's well (x^2 + y^2) / 1000."""
    return (np.square(x) + np.square(y)) / 1000.0


def best_of(repeats: int, job) -> tuple[float, float]:
    """The shortest wall time and CPU time of ``repeats`` calls (s); on a shared machine the
    CPU time says more."""
    wall, cpu = [], []
    for _ in range(repeats):
        started, started_cpu = time.perf_counter(), time.process_time()
        job()
        wall.append(time.perf_counter() - started)
        cpu.append(time.process_time() - started_cpu)
    return min(wall), min(cpu)


def speed(args: argparse.Namespace) -> None:
    """Stage timings of one comparison (module docstring)."""
    rng = np.random.default_rng(0)
    start = np.column_stack(
        [rng.uniform(-400, 400, args.robots), rng.uniform(-300, 300, args.robots),
         rng.uniform(-np.pi, np.pi, args.robots)]
    )  # fmt: skip
    shape = (args.robots, args.duration, args.rate, 7.0, 21.8)
    ensemble = table(walk(rng, args.runs, *shape, start=start))
    real = table(add_noise(walk(rng, 1, *shape, start=start), rng, 0.5, 1.0))
    context = MatchContext(
        field=parabolic,
        minimum_mm=(0.0, 0.0),
        success_radius_mm=50.0,
        assumed_speed_mm_s=7.0,
        assumed_pivot_deg_s=21.8,
    )
    settings = MatchSettings()
    aligned = align(real, ensemble, step_s=None)
    stages = {
        "align": lambda: align(real, ensemble),
        "envelope": lambda: compare_envelope(aligned),
        "motion": lambda: compare_motion(aligned, np.full(args.robots, 7.0), np.full((args.robots, 2), 21.8), settings),
        "swarm": lambda: compare_swarm(aligned, context, settings),
        "compare": lambda: compare(real, ensemble, context, settings),
    }  # fmt: skip
    figures = {name: best_of(args.repeats, job) for name, job in stages.items()}
    print(
        f"{args.runs} runs x {args.robots} robots x {args.duration:g} s at {args.rate:g}/s "
        f"({len(ensemble):,} ensemble rows)"
    )
    print(f"  {'stage':10s} {'wall':>7s} {'cpu':>7s}")
    for name, (wall, cpu) in figures.items():
        print(f"  {name:10s} {wall:6.2f}s {cpu:6.2f}s")
    times = {
        f"{name}_{kind}_s": round(value, 3)
        for name, pair in figures.items()
        for kind, value in zip(("wall", "cpu"), pair, strict=True)
    }
    print(json.dumps({"bench": "match", "mode": "speed", **vars(args), **times}))


def wilson(successes: int, trials: int, z: float = 1.96) -> tuple[float, float]:
    """The 95% Wilson score interval of a binomial rate."""
    if trials == 0:
        return float("nan"), float("nan")
    p = successes / trials
    centre = (p + z * z / (2 * trials)) / (1 + z * z / trials)
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials**2)) / (1 + z * z / trials)
    return max(0.0, centre - half), min(1.0, centre + half)


def simulate(config, runs: int, first_run: int, poses, duration_s: float, broken=None):
    """Trajectories of ``runs`` runs of CS-CPVM from ``poses``; ``broken`` maps a run of this
    batch to (robot index, factor on its straight speed and pivot rates)."""
    from sim_backend.controllers.pvm import PVMConfig, PVMController
    from sim_backend.world import motion as world_motion
    from sim_backend.world.config import TICKS_PER_SECOND
    from sim_backend.world.trajectory import iter_samples, trajectory_rows
    from sim_backend.world.world import World

    world = World(config, runs=runs, poses=poses, first_run=first_run)
    columns = [world_motion.SPEED, world_motion.TURN_L, world_motion.TURN_R]
    for run, (robot, factor) in (broken or {}).items():
        world.profiles[run, robot, columns] *= factor
    world.attach(PVMController(PVMConfig(algorithm="cs-cpvm")))
    ticks = int(round(duration_s * TICKS_PER_SECOND))
    rows = [trajectory_rows(s, world.uid) for s in iter_samples(world, ticks, 3)]
    return pd.concat(rows, ignore_index=True)


def trial_context() -> MatchContext:
    """The trial's facts as the thesis preset assumes them (7 mm/s, 180 degrees in 256 ticks)."""
    from sim_backend.controllers.pvm import SUCCEEDED
    from sim_backend.world.config import TICKS_PER_SECOND
    from sim_backend.world.light import parabolic as field

    return MatchContext(
        field=field,
        minimum_mm=(0.0, 0.0),
        success_radius_mm=50.0,
        assumed_speed_mm_s=7.0,
        assumed_pivot_deg_s=180.0 * TICKS_PER_SECOND / 256.0,
        success_state=SUCCEEDED,
    )


def one_pool(args: argparse.Namespace, pool: int, tally: dict[str, list[int]]) -> None:
    """One ensemble and its "real" runs of every condition, judged; adds to ``tally``
    ({condition: [right, trials]})."""
    from sim_backend.world.config import WorldConfig
    from sim_backend.world.formation import initial_poses
    from sim_backend.world.rng import setup_generator

    config = WorldConfig(robots=args.robots, seed=1000 + pool)
    poses = initial_poses(
        setup_generator(config.seed, 10_000), args.robots, config.arena, config.formation, 33.0
    )
    k = args.per_pool
    rng = np.random.default_rng(pool)
    broken, conditions = {}, ["null"] * (NULL_SHARE * k)
    for name, factor in FAULTS.items():
        for _ in range(k):
            broken[args.runs + len(conditions)] = (int(rng.integers(args.robots)), factor)
            conditions.append(name)
    runs = simulate(config, args.runs + len(conditions), 0, poses, args.duration, broken)
    noisy = config.model_copy(
        update={"light": config.light.model_copy(update={"noise_sd": LIGHT_NOISE_SD})}
    )
    light = simulate(noisy, k, args.runs + len(conditions), poses, args.duration)
    ensemble = runs[runs["run"] < args.runs]
    context = trial_context()
    reals = [(c, runs[runs["run"] == args.runs + i]) for i, c in enumerate(conditions)]
    reals += [("light", light[light["run"] == i]) for i in range(k)]
    for i, (condition, real) in enumerate(reals):
        result = compare(real.assign(run=0), ensemble, context)
        said = result.headline == "disagree"
        if condition in FAULTS:
            uid = broken[args.runs + i][0]  # world uids are the robot indices
            named = any(re.search(rf"\buid {uid}\b", c.text) for c in result.verdict.failing)
            right = said and named
        else:
            right = said if condition == "light" else not said
        tally.setdefault(condition, [0, 0])
        tally[condition][0] += int(right)
        tally[condition][1] += 1
        if condition == "null" and said and args.verbose:
            print("  false alarm:", "; ".join(c.text for c in result.verdict.failing))


def verdicts(args: argparse.Namespace) -> None:
    """Error rates of the headline (module docstring)."""
    if args.quick:
        args.pools, args.per_pool, args.duration = 1, 5, 120.0
    tally: dict[str, list[int]] = {}
    started = time.perf_counter()
    for pool in range(args.first_pool, args.first_pool + args.pools):
        one_pool(args, pool, tally)
        print(
            f"pool {pool + 1 - args.first_pool}/{args.pools} done ({time.perf_counter() - started:.0f} s)",
            flush=True,
        )
    print(
        f"{args.runs} simulated runs x {args.robots} robots x {args.duration:g} s, "
        f"{args.pools} pools x {args.per_pool} trials per condition"
    )
    labels = {
        "null": "false alarms (a simulated run said disagree)",
        "dead": "dead motors named",
        "half": "50% speed named",
        "quarter": "25% speed named",
        "light": "light-sensor noise: disagree",
    }
    out = {}
    for condition, (right, trials) in tally.items():
        rate = right / trials if condition != "null" else 1 - right / trials
        hits = right if condition != "null" else trials - right
        low, high = wilson(hits, trials)
        print(
            f"  {labels[condition]:46s} {100 * rate:5.1f}%  [{100 * low:.1f}, {100 * high:.1f}]  n={trials}"
        )
        out[condition] = {
            "rate": round(rate, 4),
            "low": round(low, 4),
            "high": round(high, 4),
            "trials": trials,
        }
    print(json.dumps({"bench": "match", "mode": "verdicts", **vars(args), "rates": out}))


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("mode", nargs="?", choices=("speed", "verdicts"), default="speed")
    parser.add_argument("--runs", type=int, default=50, help="simulated runs per comparison")
    parser.add_argument(
        "--robots", type=int, default=None, help="default: 30 (speed), 15 (verdicts)"
    )
    parser.add_argument(
        "--duration", type=float, default=None, help="seconds; default: 500 (speed), 150 (verdicts)"
    )
    parser.add_argument("--rate", type=float, default=10.0, help="samples per second (speed)")
    parser.add_argument("--repeats", type=int, default=3, help="(speed)")
    parser.add_argument("--pools", type=int, default=20, help="ensembles (verdicts)")
    parser.add_argument(
        "--per-pool", type=int, default=10, help="trials per condition and pool (verdicts)"
    )
    parser.add_argument(
        "--first-pool", type=int, default=0, help="the first pool's seed (verdicts: to add pools)"
    )
    parser.add_argument("--quick", action="store_true", help="a small size (verdicts)")
    parser.add_argument("--verbose", action="store_true", help="print each false alarm's checks")
    args = parser.parse_args()
    if args.mode == "speed":
        args.robots, args.duration = args.robots or 30, args.duration or 500.0
        speed(args)
    else:
        args.robots, args.duration = args.robots or 15, args.duration or 150.0
        verdicts(args)


if __name__ == "__main__":
    main()

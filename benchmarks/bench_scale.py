"""Scale-out on this machine: the headline swarm study through ``local`` and through ``ray``,
the throughput of a sweep, and the cost of one chunk at 10,000 robots (a figure to read, not a
test).

``scale_overhead`` runs ``kilostation swarm-study`` twice as a user would, each in a fresh
process end to end (imports, compiling, a Ray started for the command, writing the outputs):
the headline table (4 algorithms x 4 conditions x 100 runs of 30 robots, 500 s) on the local
executor and on Ray; ratio = ray_s / local_s. ``sweep`` runs a 6-point grid (30, 100 and 300
robots x message success 1.0 and 0.8, 25 runs of S-CPVM, 200 s) on a Ray already started and
warmed, in robot-ticks per second. ``chunk_10000`` times one chunk of 25 runs of 10,000 robots
(the arena scaled to the thesis density) on one thread, as one Ray task holds one CPU, for a
short stretch, and extrapolates the chunk to the study's 500 s. ``--quick`` shortens all three.
Ends with one JSON line per case.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HEADLINE_RUNS, HEADLINE_S = 100, 500.0
SWEEP = """
[study]
algorithm = "s-cpvm"
runs = {runs}
duration_s = {duration}

[grid]
robots = [30, 100, 300]
msg_success = [1.0, 0.8]
"""


def time_command(argv: list[str]) -> float:
    """Wall seconds of one kilostation command in a fresh process."""
    start = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "station.apps.cli", *argv], check=True, capture_output=True
    )
    return time.perf_counter() - start


def scale_overhead(runs: int, duration_s: float, folder: Path) -> dict:
    """The headline study through local and through ray, end to end."""
    study = ["swarm-study", "--runs", str(runs), "--duration", str(duration_s)]
    local_s = time_command([*study, "--out", str(folder / "local")])
    ray_s = time_command([*study, "--out", str(folder / "ray"), "--executor", "ray"])
    return {
        "bench": "scale_overhead",
        "runs": runs,
        "duration_s": duration_s,
        "local_s": round(local_s, 1),
        "ray_s": round(ray_s, 1),
        "ratio": round(ray_s / local_s, 3),
    }


def sweep_throughput(runs: int, duration_s: float, folder: Path) -> dict:
    """Robot-ticks per second of a 6-point sweep on a started, warmed Ray."""
    import tomllib

    from sim_backend.executors.ray_cluster import RayExecutor
    from sim_backend.sweep.runner import run_sweep, sweep_robot_ticks
    from sim_backend.sweep.spec import parse_sweep

    def sweep_of(text: str):
        return parse_sweep(tomllib.loads(text), "bench")

    warm = sweep_of(SWEEP.format(runs=2, duration=4.0))
    sweep = sweep_of(SWEEP.format(runs=runs, duration=duration_s))
    with RayExecutor() as executor:
        run_sweep(warm, folder / "warm", executor)  # every worker compiles its kernels
        start = time.perf_counter()
        result = run_sweep(sweep, folder / "sweep", executor)
        seconds = time.perf_counter() - start
    assert result.complete
    return {
        "bench": "sweep",
        "points": len(sweep.points),
        "robot_ticks_per_s": round(sweep_robot_ticks(sweep) / seconds),
        "seconds": round(seconds, 1),
    }


def chunk_10000(seconds_simulated: float) -> dict:
    """One chunk of 25 runs of 10,000 robots on one thread, extrapolated to 500 s."""
    import numba

    from sim_backend.controllers.pvm import PVMConfig, PVMController
    from sim_backend.study.config import StudyConfig
    from sim_backend.study.runner import world_config
    from sim_backend.world.config import ArenaConfig, WorldConfig
    from sim_backend.world.world import World
    from vision_tracker.layout import ARENA_HEIGHT_MM, ARENA_WIDTH_MM

    robots, runs = 10_000, 25
    scale = math.sqrt(robots / 30)
    arena = ArenaConfig(width_mm=ARENA_WIDTH_MM * scale, height_mm=ARENA_HEIGHT_MM * scale)
    study = StudyConfig(robots=robots, world=WorldConfig(arena=arena))
    condition = study.conditions[-1]  # 10 mm noise, 0.8 success: the costliest
    numba.set_num_threads(1)
    warm = World(world_config(study.model_copy(update={"robots": 50}), condition), runs=1)
    warm.attach(PVMController(PVMConfig(algorithm="s-cpvm")))
    warm.run(2)
    start = time.perf_counter()
    world = World(world_config(study, condition), runs=runs)
    world.attach(PVMController(PVMConfig(algorithm="s-cpvm")))
    setup_s = time.perf_counter() - start
    ticks = round(seconds_simulated * 31)
    start = time.perf_counter()
    world.run(ticks)
    run_s = time.perf_counter() - start
    rate = robots * runs * ticks / run_s
    chunk_s = setup_s + robots * runs * round(HEADLINE_S * 31) / rate
    return {
        "bench": "chunk_10000",
        "robots": robots,
        "runs": runs,
        "ticks_timed": ticks,
        "robot_ticks_per_s": round(rate),
        "chunk_500s_s": round(chunk_s),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short versions (a smoke test)")
    args = parser.parse_args()
    lines = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        runs, duration = (25, 50.0) if args.quick else (HEADLINE_RUNS, HEADLINE_S)
        lines.append(scale_overhead(runs, duration, folder))
        print(f"headline study, {runs} runs x {duration:g} s: {lines[-1]}")
        runs, duration = (5, 20.0) if args.quick else (25, 200.0)
        lines.append(sweep_throughput(runs, duration, folder))
        print(f"sweep, 6 points x {runs} runs x {duration:g} s: {lines[-1]}")
    lines.append(chunk_10000(0.5 if args.quick else 2.0))
    print(f"one chunk at 10,000 robots: {lines[-1]}")
    for line in lines:
        print(json.dumps(line))


if __name__ == "__main__":
    main()

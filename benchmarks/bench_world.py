"""Speed of the Kilobot world in robot-ticks per second (a figure to read, not a test).

Cases: the thesis study batched (100 runs x 30 robots, S-CPVM, 10 mm distance noise and
0.8 message success), the same under the kilombo preset (Kilombo's rules: 0.02 s steps, so
about 1.6 loops per tick), one run of 1,000 robots and one of 10,000 (same program, the
thesis's robot density), and the whole headline table (4 algorithms x 4 conditions x 100
runs x 15,500 ticks on the parabolic well). Rates are robot-ticks of simulated time per
second; robot_steps_per_s counts every robot's loop. Compilation is done before timing. Anchors
(Kilombo, single thread, this class of machine): 3.9 M robot-steps/s at 1,000 robots,
1.4 M at 10,000. Ends with one JSON line per case. ``--quick`` runs short versions.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time

from sim_backend.controllers.pvm import PVMConfig, PVMController
from sim_backend.study.config import HEADLINE_CONDITIONS, StudyConfig
from sim_backend.study.runner import run_study
from sim_backend.world.config import ArenaConfig, CommsConfig, WorldConfig
from sim_backend.world.rules import apply_preset
from sim_backend.world.world import World
from vision_tracker.layout import ARENA_HEIGHT_MM, ARENA_WIDTH_MM

THESIS_ROBOTS = 30


def world_config(robots: int, preset: str = "thesis") -> WorldConfig:
    """The S-CPVM world with messages and noise on, the arena scaled to the thesis density."""
    scale = math.sqrt(robots / THESIS_ROBOTS)
    arena = ArenaConfig(width_mm=ARENA_WIDTH_MM * scale, height_mm=ARENA_HEIGHT_MM * scale)
    world = WorldConfig(
        robots=robots, arena=arena, comms=CommsConfig(distance_noise_mm=10, msg_success=0.8), seed=1
    )
    return apply_preset(world, preset)


def time_world(robots: int, runs: int, ticks: int, preset: str = "thesis") -> tuple[float, float]:
    """Robot-ticks and robot-steps per second of ``ticks`` ticks (after a compile warm-up)."""
    warm = World(world_config(robots, preset), runs=min(runs, 2))
    warm.attach(PVMController(PVMConfig(algorithm="s-cpvm")))
    warm.run(5)
    world = World(world_config(robots, preset), runs=runs)
    world.attach(PVMController(PVMConfig(algorithm="s-cpvm")))
    start = time.perf_counter()
    world.run(ticks)
    seconds = time.perf_counter() - start
    return robots * runs * ticks / seconds, robots * runs * world.steps / seconds


def time_headline(runs: int, duration_s: float) -> tuple[float, float]:
    """(seconds, robot-ticks per second) of the headline table."""
    study = StudyConfig(runs=runs, duration_s=duration_s, conditions=HEADLINE_CONDITIONS)
    start = time.perf_counter()
    run_study(study)
    seconds = time.perf_counter() - start
    total = (
        len(study.entries)
        * len(HEADLINE_CONDITIONS)
        * runs
        * THESIS_ROBOTS
        * round(duration_s * 31)
    )
    return seconds, total / seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short runs (a smoke test)")
    args = parser.parse_args()
    quick = args.quick
    cases = [
        ("thesis_batched", 30, 100, 1550 if quick else 15500, "thesis"),
        ("kilombo_batched", 30, 100, 1550 if quick else 15500, "kilombo"),
        ("one_run_1000", 1000, 1, 310 if quick else 3100, "thesis"),
        ("one_run_10000", 10000, 1, 31 if quick else 620, "thesis"),
    ]
    lines = []
    threads = os.environ.get("NUMBA_NUM_THREADS", str(os.cpu_count()))
    for name, robots, runs, ticks, preset in cases:
        rate, steps = time_world(robots, runs, ticks, preset)
        print(
            f"{name:16s} {robots:6d} robots x {runs:3d} runs x {ticks:6d} ticks: {rate / 1e6:6.2f} M robot-ticks/s ({steps / 1e6:.2f} M robot-steps/s)"
        )
        lines.append(
            {
                "bench": name,
                "robots": robots,
                "runs": runs,
                "robot_ticks_per_s": round(rate),
                "robot_steps_per_s": round(steps),
            }
        )
    runs, duration = (10, 50.0) if quick else (100, 500.0)
    seconds, rate = time_headline(runs, duration)
    print(
        f"headline table   4 x 4 x {runs} runs x {duration:g} s: {seconds:.1f} s ({rate / 1e6:.2f} M robot-ticks/s)"
    )
    lines.append(
        {
            "bench": "headline_table",
            "robots": THESIS_ROBOTS,
            "runs": runs,
            "robot_ticks_per_s": round(rate),
            "seconds": round(seconds, 1),
        }
    )
    print(f"threads: {threads} (NUMBA_NUM_THREADS; the runs of a batch run in parallel)")
    for line in lines:
        print(json.dumps(line))


if __name__ == "__main__":
    main()

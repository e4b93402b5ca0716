"""Speed of C programs in the world: the native CS-CPVM against the vectorised one.

Robot-ticks per second of the same study world run by the CS-CPVM's C source in the host
runtime (sim_backend/native) and by the vectorised Python controller (a figure to read, not
a test). Cases: the thesis study batched (100 runs x 30 robots, all threads), one run of
1,000 robots (the thesis's density), and one run of 100 robots on one thread, the size of
Kilombo's published-class figure (9.3 M robot-steps/s, single thread, in
spec/swarm-algorithms.md). Builds and compilation happen before timing. Ends with one JSON
line per case. ``--quick`` runs short versions.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numba

from sim_backend.controllers.pvm import PVMConfig, PVMController
from sim_backend.native.thesis import native_pvm_controller
from sim_backend.world.config import ArenaConfig, CommsConfig, WorldConfig
from sim_backend.world.world import World

THESIS_ARENA = (1113.0, 889.0)
THESIS_ROBOTS = 30
KILOMBO_100_ROBOTS = 9.3e6


def world_config(robots: int) -> WorldConfig:
    """The study's world with messages and noise on, the arena scaled to the thesis density."""
    scale = math.sqrt(robots / THESIS_ROBOTS)
    arena = ArenaConfig(width_mm=THESIS_ARENA[0] * scale, height_mm=THESIS_ARENA[1] * scale)
    return WorldConfig(
        robots=robots, arena=arena, comms=CommsConfig(distance_noise_mm=10, msg_success=0.8), seed=1
    )


def rate(make_controller, robots: int, runs: int, ticks: int) -> float:
    """Robot-ticks per second of ``ticks`` ticks, after a warm-up run that builds and compiles."""
    warm = World(world_config(robots), runs=min(runs, 2))
    warm.attach(make_controller())
    warm.run(5)
    world = World(world_config(robots), runs=runs)
    world.attach(make_controller())
    start = time.perf_counter()
    world.run(ticks)
    return robots * runs * ticks / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short runs (a smoke test)")
    args = parser.parse_args()
    threads = numba.get_num_threads()
    cases = [
        ("thesis_batched", 30, 100, 1550 if args.quick else 15500, threads),
        ("one_run_1000", 1000, 1, 310 if args.quick else 3100, threads),
        ("one_run_100_one_thread", 100, 1, 1550 if args.quick else 15500, 1),
    ]
    lines = []
    for name, robots, runs, ticks, case_threads in cases:
        numba.set_num_threads(case_threads)
        native = rate(lambda: native_pvm_controller(algorithm="cs-cpvm"), robots, runs, ticks)
        vectorised = rate(
            lambda: PVMController(PVMConfig(algorithm="cs-cpvm")), robots, runs, ticks
        )
        print(
            f"{name:24s} {robots:5d} robots x {runs:3d} runs, {case_threads} thread(s): "
            f"native {native / 1e6:6.2f} M, vectorised {vectorised / 1e6:6.2f} M robot-ticks/s"
        )
        lines.append(
            {
                "bench": name,
                "robots": robots,
                "runs": runs,
                "threads": case_threads,
                "native_robot_ticks_per_s": round(native),
                "vectorised_robot_ticks_per_s": round(vectorised),
            }
        )
    numba.set_num_threads(threads)
    anchor = lines[-1]["native_robot_ticks_per_s"]
    print(
        f"Kilombo's figure at 100 robots on one thread: {KILOMBO_100_ROBOTS / 1e6:.1f} M "
        f"robot-steps/s; native here {anchor / 1e6:.2f} M ({anchor / KILOMBO_100_ROBOTS:.0%})"
    )
    for line in lines:
        print(json.dumps(line))


if __name__ == "__main__":
    main()

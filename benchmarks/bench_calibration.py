"""How long calibrating a virtual swarm takes, in lab and wall seconds, and how well it ends.

30 of the virtual lab's physical robots (hidden truths: motor spread, drift, weak robots),
filmed by the virtual camera and tracked, on the sim backend (it runs as fast as it
computes, so wall seconds are the cost of the procedure, its camera and its tracker):

- ``calibrate roster``: READUID bit by bit; ``uids_correct`` counts robots whose uid was
  read right (robots carry tags that are not their uids).
- ``calibrate motors``: ``spread_before_pct`` is the largest (max - min) / median of the
  robots' pivot rates and speed at the factory values, by the truths; the errors after are
  the largest over the robots that can reach the targets at all, by the truths (what their
  EEPROM values now make them do); ``unreachable`` counts the others (weak robots), which
  the procedure reports.

One JSON line each. Goals: roster under 2 lab minutes, motors under 10, every robot within
5% after.

Usage: python benchmarks/bench_calibration.py [--robots 30] [--seed 11]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from sim_backend.programs import load_registry
from sim_backend.virtual_lab.true_motion import reach_of, true_figures
from sim_backend.world.config import WorldConfig
from station.backend.sim import SimBackend
from station.procedures.calibration.motors import MotorOptions, calibrate_motors
from station.procedures.calibration.roster import read_roster
from station.procedures.calibration.session import Session
from vision_tracker.roster import Roster

SPACING_MM = 170.0  # 30 robots on a 6 x 5 grid well inside the 1113 x 889 mm arena


def swarm(robots: int, seed: int, uids, tags, roster: Roster) -> SimBackend:
    """The physical robots, on a grid, tracked with ``roster``."""
    world = WorldConfig(
        robots=robots, seed=seed, formation={"kind": "grid", "spacing_mm": SPACING_MM}
    )
    return SimBackend(
        world,
        uids=uids,
        physical=True,
        tracked=True,
        tags=tags,
        roster=roster,
        camera_fps=4.0,
    )


def bench_roster(robots: int, seed: int, folder: Path) -> dict:
    rng = np.random.default_rng(seed)
    uids = [int(u) for u in rng.choice(np.arange(1, 0xFFFF), robots, replace=False)]
    tags = list(range(1, robots + 1))
    start = time.perf_counter()
    with swarm(robots, seed, uids, tags, Roster.from_tags(tags)) as backend:
        result = read_roster(backend, tags, Session(folder, notify=lambda text: None))
    wall = time.perf_counter() - start
    correct = sum(result.uid_of(t) == u for t, u in zip(tags, uids, strict=True))
    return {
        "bench": "calibrate_roster",
        "robots": robots,
        "lab_s": round(result.lab_s, 1),
        "wall_s": round(wall, 1),
        "uids_correct": int(correct),
    }


def bench_motors(robots: int, seed: int, folder: Path) -> dict:
    uids = list(range(1, robots + 1))
    program = load_registry().get("calibration").program
    options = MotorOptions(arena_mm=(1113.0, 889.0))
    start = time.perf_counter()
    with swarm(robots, seed, uids, uids, Roster.from_tags(uids)) as backend:
        before = true_figures(backend.live)
        reach = reach_of(backend.live)
        result = calibrate_motors(backend, program, Session(folder, notify=lambda t: None), options)
        after = true_figures(backend.live)
    wall = time.perf_counter() - start
    can = (reach["left_deg_s"] >= 45) & (reach["right_deg_s"] >= 45) & (reach["speed_mm_s"] >= 10)
    spread = max(
        100 * np.ptp(before[k]) / np.median(before[k])
        for k in ("left_deg_s", "right_deg_s", "speed_mm_s")
    )
    turn = max(np.abs(after[k][can] / 45 - 1).max() for k in ("left_deg_s", "right_deg_s"))
    return {
        "bench": "calibrate_motors",
        "robots": robots,
        "lab_s": round(result.lab_s, 1),
        "wall_s": round(wall, 1),
        "spread_before_pct": round(float(spread), 1),
        "max_turn_error_pct": round(100 * float(turn), 2),
        "max_speed_error_pct": round(
            100 * float(np.abs(after["speed_mm_s"][can] / 10 - 1).max()), 2
        ),
        "max_drift_deg_10cm": round(float(np.abs(after["drift_deg_10cm"][can]).max()), 2),
        "unreachable": int((~can).sum()),
        "reported_unreachable": int((~result.reachable).sum()),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=30)
    parser.add_argument("--seed", type=int, default=11)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as folder:
        for bench in (bench_roster, bench_motors):
            record = bench(args.robots, args.seed, Path(folder) / bench.__name__)
            print(json.dumps(record), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

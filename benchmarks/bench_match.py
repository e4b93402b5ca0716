"""Speed of the matched-trial comparison: 50 simulated runs x 30 robots x 500 s at 10 samples/s
(synthetic Kilobot walks) against one real run, stage by stage, best of three.

Prints the wall and CPU time of each stage and of ``compare`` as a whole, then one JSON line.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from station.procedures.matching.align import align
from station.procedures.matching.compare import compare
from station.procedures.matching.context import MatchContext, MatchSettings
from station.procedures.matching.envelope import compare_envelope
from station.procedures.matching.motion import compare_motion
from station.procedures.matching.swarm import compare_swarm
from station.procedures.matching.synthetic import add_noise, table, walk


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=50)
    parser.add_argument("--robots", type=int, default=30)
    parser.add_argument("--duration", type=float, default=500.0, help="seconds")
    parser.add_argument("--rate", type=float, default=10.0, help="samples per second")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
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
    print(json.dumps({"bench": "match", **vars(args), **times}))


if __name__ == "__main__":
    main()

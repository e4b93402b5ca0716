"""Side-by-side speed of the particle study against pyswarms, in one run.

Problem: 100 runs x 100 iterations x 30 particles of 2-D Rastrigin (standard setting).
Pairs: our canonical PSO vs pyswarms GlobalBestPSO; our NPSO (radius 1, alternating sweep,
noise sigma 0.5 with re-evaluated memory) vs pyswarms LocalBestPSO (k = 5). Then the whole
full-size thesis study (every function, noise level and both algorithms, arena setting).
Prints evaluations per second and ratios, and one JSON line per case.
"""

from __future__ import annotations

import argparse
import json
import logging
import time

import numpy as np

from sim_backend.pso.blocks import default_threads
from sim_backend.pso.canonical import run_pso
from sim_backend.pso.config import StudyConfig
from sim_backend.pso.functions import make_problem, rastrigin
from sim_backend.pso.neighbourhood import run_npso
from sim_backend.pso.params import SwarmParams
from sim_backend.pso.study import iter_study


def ours(
    algorithm, runs: int, iterations: int, sigma: float, threads: int | None = None
) -> tuple[float, int]:
    """Best-of-three wall time and evaluations of one batch of our runs."""
    problem = make_problem("rastrigin", "standard")
    params = SwarmParams(iterations=iterations, sigma=sigma)
    algorithm(problem, params, 2, np.random.default_rng(1))  # compile / warm up
    times = []
    for _ in range(3):
        started = time.perf_counter()
        trace = algorithm(problem, params, runs, np.random.default_rng(0), threads=threads)
        times.append(time.perf_counter() - started)
    return min(times), trace.evaluations


def pyswarms_runs(kind: str, runs: int, iterations: int) -> tuple[float, int]:
    """Best-of-two wall time and evaluations of ``runs`` separate pyswarms optimisations."""
    import pyswarms

    logging.getLogger("pyswarms").setLevel(logging.ERROR)
    bounds = (np.full(2, -5.12), np.full(2, 5.12))
    options = {"c1": 2.0, "c2": 1.0, "w": 0.5}
    if kind == "local":
        options.update(k=5, p=2)
    optimizer_class = (
        pyswarms.single.GlobalBestPSO if kind == "global" else pyswarms.single.LocalBestPSO
    )

    def objective(x: np.ndarray) -> np.ndarray:
        return rastrigin(x)

    np.random.seed(0)  # noqa: NPY002 (pyswarms draws from the legacy global generator)
    times = []
    for _ in range(2):
        started = time.perf_counter()
        for _ in range(runs):
            optimizer = optimizer_class(
                n_particles=30, dimensions=2, options=options, bounds=bounds
            )
            optimizer.optimize(objective, iters=iterations, verbose=False)
        times.append(time.perf_counter() - started)
    return min(times), runs * iterations * 30


def report(bench: str, ours_result: tuple[float, int], peer_result: tuple[float, int]) -> dict:
    """Print one pair's figures and return its JSON record."""
    ours_rate = ours_result[1] / ours_result[0]
    peer_rate = peer_result[1] / peer_result[0]
    print(
        f"{bench}: ours {ours_result[0] * 1000:.0f} ms ({ours_rate / 1e6:.2f} M evals/s), "
        f"pyswarms {peer_result[0]:.2f} s ({peer_rate / 1e3:.0f} k evals/s), "
        f"ratio {ours_rate / peer_rate:.1f}x"
    )
    return {
        "bench": bench,
        "ours_evals_per_s": round(ours_rate),
        "peer_evals_per_s": round(peer_rate),
        "ratio": round(ours_rate / peer_rate, 2),
    }


def full_study_seconds(config: StudyConfig) -> float:
    """Wall time of every chunk of a study (computation only, outputs not written)."""
    list(iter_study(config.model_copy(update={"runs": 2, "chunk_runs": 2})))  # warm up
    started = time.perf_counter()
    for _ in iter_study(config):
        pass
    return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="10 runs instead of 100")
    args = parser.parse_args()
    runs = 10 if args.quick else 100
    iterations = 100
    peer_global = pyswarms_runs("global", runs, iterations)
    peer_local = pyswarms_runs("local", runs, iterations)
    threads = default_threads()
    records = [
        report("pso_vs_pyswarms_global", ours(run_pso, runs, iterations, 0.0), peer_global),
        report("npso_vs_pyswarms_local", ours(run_npso, runs, iterations, 0.5), peer_local),
        report(
            "pso_vs_pyswarms_global_1thread",
            ours(run_pso, runs, iterations, 0.0, threads=1),
            peer_global,
        ),
        report(
            "npso_vs_pyswarms_local_1thread",
            ours(run_npso, runs, iterations, 0.5, threads=1),
            peer_local,
        ),
    ]
    print(f"(ours on {threads} threads unless marked 1thread; pyswarms is single-threaded)")
    config = StudyConfig(runs=runs)
    seconds = full_study_seconds(config)
    scenario_count = sum(len(config.noise[f]) for f in config.functions) * len(config.algorithms)
    print(f"full study: {scenario_count} scenarios x {runs} runs in {seconds:.2f} s")
    for record in records:
        print(json.dumps(record))
    print(
        json.dumps(
            {
                "bench": "full_pso_study",
                "scenarios": scenario_count,
                "runs": runs,
                "seconds": round(seconds, 3),
            }
        )
    )


if __name__ == "__main__":
    main()

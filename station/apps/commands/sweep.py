"""``kilostation sweep``: a grid or a list of swarm studies, summarised in one table."""

from __future__ import annotations

import argparse
from pathlib import Path

from station.apps.executors import add_executor_options


def register(subparsers) -> None:
    """Add the ``sweep`` subcommand."""
    parser = subparsers.add_parser(
        "sweep",
        help="run a grid or a list of swarm studies and tabulate each point's summary",
        description=(
            "Runs every point of SPEC.toml (a [study] table of base settings, then a [grid] of "
            "value lists or [[points]] tables) as a swarm study; writes sweep.parquet, "
            "sweep.csv, sweep.md and figures/<parameter>.png (each metric against each swept "
            "parameter) under --out, and each point's finished chunks under "
            "--out/points/<point>/parts: the same command again computes only what is missing."
        ),
    )
    parser.add_argument("spec", type=Path, metavar="SPEC.toml", help="the sweep file")
    parser.add_argument("--out", required=True, type=Path, help="output folder")
    add_executor_options(parser)
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Run the sweep with one progress bar; a first Ctrl-C cancels what is running and writes
    the table of what finished (exit 130)."""
    from sim_backend.sweep.outputs import write_sweep
    from sim_backend.sweep.runner import finished_sweep_ticks, run_sweep, sweep_robot_ticks
    from sim_backend.sweep.spec import load_sweep
    from station.apps.executors import make_executor, writing_outputs
    from station.apps.progress import interrupted, long_work
    from station.outputs import prepare_output_dir

    sweep = load_sweep(args.spec)
    check_fits(sweep, args)
    executor = make_executor(args)
    out = prepare_output_dir(args.out, "--out")
    head_start = finished_sweep_ticks(sweep, out)
    with (
        executor,
        long_work(
            "sweep",
            total=sweep_robot_ticks(sweep),
            initial=head_start,
            unit="robot-ticks",
            unit_scale=True,
            stopping="writing the points finished so far",
        ) as work,
    ):
        result = run_sweep(sweep, out, executor, work.update, work.stop)
    with writing_outputs(out):
        written = write_sweep(result, sweep, out, args.spec.name)
    print(f"sweep: {result.points_complete} of {result.points_total} points finished; wrote")
    for path in written:
        print(f"  {path}")
    if not result.complete:
        return interrupted("sweep", "the same command computes only what is missing")
    return 0


def check_fits(sweep, args: argparse.Namespace) -> None:
    """Refuse, before any work, a sweep that would not fit in this machine's memory."""
    from sim_backend.executors.footprint import combined
    from sim_backend.study.footprint import study_footprint
    from station.apps.memory import check_memory, local_workers

    workers = local_workers(args)
    needed = combined([study_footprint(p.study, workers) for p in sweep.points]).total
    runs = sum(point.study.runs for point in sweep.points)
    check_memory(
        needed,
        f"sweep {args.spec} of {len(sweep.points)} points ({runs} runs)",
        "the runs or robots of its points",
    )

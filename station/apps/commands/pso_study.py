"""``kilostation pso-study``: the particle study (PSO vs neighbourhood PSO under noise)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from station.apps.executors import (
    add_executor_options,
    make_executor,
    stopped_at_once,
    study_parts,
    writing_outputs,
)
from station.apps.options import NumberList, integer, non_negative_float, positive_int, seed
from station.apps.progress import interrupted, long_work
from station.errors import StationError

FUNCTIONS = ("sphere", "rastrigin", "rosenbrock")
QUICK = {"runs": 10, "iterations": 30, "particles": 20, "chunk_runs": 10}
# Study fields -> the option that sets them (for errors that name what the user typed).
OPTIONS = {
    "runs": "--runs",
    "iterations": "--iterations",
    "particles": "--particles",
    "seed": "--seed",
    "setting": "--setting",
    "memory": "--memory",
    "schedule": "--inertia",
    "functions": "--functions",
    "algorithms": "--algorithms",
    "noise": "--noise",
}


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``pso-study`` subcommand."""
    parser = subparsers.add_parser(
        "pso-study",
        help="run the particle study: canonical PSO vs neighbourhood PSO under noise",
        description=(
            "Monte-Carlo study of canonical PSO and neighbourhood PSO on Sphere, Rastrigin and "
            "Rosenbrock under square-root measurement noise. Writes runs.parquet, summary.csv, "
            "summary.md and figures/<function>.png under --out (made if missing; those files "
            "are replaced, others left alone), and each finished chunk of runs under "
            "--out/parts: the same command again computes only the chunks missing (a folder of "
            "other settings is refused). Defaults are the thesis study: 30 particles, "
            "100 iterations, 100 runs, every function, noise level and algorithm, arena "
            "setting. Options override --quick, which overrides --config."
        ),
    )
    add_study_arguments(parser)
    parser.set_defaults(handler=run)


def add_study_arguments(parser: argparse.ArgumentParser) -> None:
    """The options that select and size a particle study."""
    parser.add_argument("--out", required=True, type=Path, help="output folder")
    parser.add_argument(
        "--config", type=Path, help="a TOML file of study settings (options override it)"
    )
    parser.add_argument("--functions", help="comma-separated: sphere,rastrigin,rosenbrock")
    parser.add_argument("--algorithms", help="comma-separated: pso,npso")
    parser.add_argument(
        "--noise",
        type=NumberList(non_negative_float),
        help="comma-separated noise levels (sigma >= 0) for every chosen function "
        "(default: the thesis levels per function)",
    )
    parser.add_argument(
        "--runs", type=positive_int, help="Monte-Carlo runs per scenario (default 100)"
    )
    parser.add_argument("--iterations", type=positive_int, help="iterations per run (default 100)")
    parser.add_argument("--particles", type=integer(2), help="particles per swarm (default 30)")
    parser.add_argument("--seed", type=seed, help="study seed (default 0)")
    parser.add_argument(
        "--setting", choices=["arena", "standard"], help="search space (default arena)"
    )
    parser.add_argument(
        "--memory",
        choices=["reevaluate", "cache"],
        help="compare stored bests by fresh noisy readings (reevaluate, default) or by the reading taken when stored",
    )
    parser.add_argument(
        "--inertia",
        choices=["constant", "linear"],
        help="inertia w = 0.5 throughout (constant, default) or decreasing 0.9 -> 0.4 (linear)",
    )
    parser.add_argument("--quick", action="store_true", help="a small study for a smoke test")
    add_executor_options(parser)


def study_config_from(args: argparse.Namespace):
    """The study configuration: the TOML file if given, then --quick, then explicit options."""
    from sim_backend.pso.config import StudyConfig, load_study_config
    from station.apps.options import build_model

    values: dict = load_study_config(args.config) if args.config else {}
    given: dict[str, str] = {}  # field -> the option that set it
    if args.quick:
        values.update(QUICK)
        given.update(dict.fromkeys(QUICK, "--quick"))
    chosen = {
        "runs": args.runs,
        "iterations": args.iterations,
        "particles": args.particles,
        "seed": args.seed,
        "setting": args.setting,
        "memory": args.memory,
        "schedule": args.inertia,
    }
    if args.functions:
        chosen["functions"] = _names(args.functions, "--functions", FUNCTIONS)
    if args.algorithms:
        chosen["algorithms"] = _names(args.algorithms, "--algorithms", ("pso", "npso"))
    if args.noise:
        functions = chosen.get("functions", values.get("functions", FUNCTIONS))
        chosen["noise"] = dict.fromkeys(functions, list(args.noise))
    for name, value in chosen.items():
        if value is not None:
            values[name] = value
            given[name] = OPTIONS[name]
    source = f"study configuration {args.config}" if args.config else None
    return build_model(StudyConfig, values, options=given, source=source)


def _names(text: str, option: str, allowed: tuple[str, ...]) -> list[str]:
    """A comma-separated list of names, each one of ``allowed`` (with a suggestion when not)."""
    import difflib

    names = [part.strip() for part in text.split(",") if part.strip()]
    for name in names:
        if name not in allowed:
            close = difflib.get_close_matches(name, allowed, n=1)
            hint = (
                f"; did you mean {close[0]!r}?" if close else f"; choose from {', '.join(allowed)}"
            )
            raise StationError(f"{option}: unknown name {name!r}{hint}")
    if not names:
        raise StationError(f"{option}: give at least one name")
    return names


def run(args: argparse.Namespace) -> int:
    """Run the study with a progress bar; on Ctrl-C write what finished and exit 130."""
    config = study_config_from(args)
    check_fits(config, args)
    return run_study_to(config, args.out, make_executor(args))


def check_fits(config, args: argparse.Namespace) -> None:
    """Refuse, before any work, a study that would not fit in this machine's memory."""
    from sim_backend.pso.footprint import study_footprint
    from station.apps.memory import check_memory, local_workers

    check_memory(
        study_footprint(config, local_workers(args)).total,
        f"pso-study of {config.runs} runs x {config.iterations} iterations x "
        f"{config.particles} particles",
        "--runs, --iterations or --particles",
    )


def run_study_to(config, out_dir: Path, executor=None) -> int:
    """Run a study into ``out_dir`` (checked first) on ``executor`` (default: this process),
    resuming from the parts there, and report progress, timing and where the files are."""
    from sim_backend.executors.local import LocalExecutor
    from sim_backend.pso.outputs import remove_study
    from sim_backend.pso.runs import RESULT_TABLES, finished_runs, run_study
    from sim_backend.pso.study import scenarios
    from station.outputs import prepare_output_dir

    prepare_output_dir(out_dir, "--out")
    total = len(scenarios(config)) * config.runs
    store = study_parts(out_dir, config, RESULT_TABLES)
    started = time.perf_counter()
    try:
        with (
            executor or LocalExecutor() as runner,
            long_work(
                "pso-study",
                total=total,
                initial=finished_runs(config, store),
                unit="run",
                stopping="writing the runs finished so far",
                shown=True,
            ) as work,
        ):
            runs = run_study(config, runner, work.update, work.stop, store)
        return report_study(config, runs, total, out_dir, time.perf_counter() - started)
    except KeyboardInterrupt:  # a second Ctrl-C: the finished chunks are kept, no summary
        kept = finished_runs(config, store)
        return stopped_at_once("pso-study", out_dir, kept, total, remove_study)


def report_study(config, runs, total: int, out_dir: Path, elapsed: float) -> int:
    """Write the outputs of the finished runs (None: none finished) and say where they are;
    exit status 0, or 130 when runs are missing."""
    from sim_backend.pso.outputs import write_study

    if runs is None:
        return interrupted("pso-study", "no run had finished; nothing written")
    with writing_outputs(out_dir):
        outputs = write_study(config, runs, out_dir)
    done = len(runs)
    stopped = done < total
    state = "interrupted: kept" if stopped else "finished"
    print(f"pso-study {state} {done} of {total} runs in {elapsed:.1f} s")
    print(f"  runs:    {outputs.runs}")
    print(f"  summary: {outputs.summary_csv}, {outputs.summary_md}")
    for figure in outputs.figures:
        print(f"  figure:  {figure}")
    if stopped:
        return interrupted("pso-study", f"kept {done} of {total} runs in {out_dir}")
    return 0

"""``kilostation swarm-study``: the four controllers under the thesis's conditions."""

from __future__ import annotations

import argparse
import difflib
import sys
from pathlib import Path

from station.errors import StationError
from station.executors import add_executor_options
from station.options import (
    MAX_WORLD_ROBOTS,
    integer,
    non_negative_float,
    positive_int,
    positive_seconds,
    probability,
    seed,
)

QUICK = dict(runs=4, duration_s=40.0)
# Study fields -> the option that sets them (for errors that name what the user typed).
OPTIONS = {
    "algorithms": "--algorithms",
    "programs": "--program",
    "conditions": "--conditions",
    "field": "--field",
    "robots": "--robots",
    "runs": "--runs",
    "duration_s": "--duration",
    "seed": "--seed",
    "preset": "--preset",
    "transmitters": "--transmitters",
    "classify": "--classify",
}


class StudyOptionError(StationError):
    """A swarm-study option is wrong (the message names the option and value)."""


def register(subparsers) -> None:
    """Add the ``swarm-study`` subcommand."""
    parser = subparsers.add_parser(
        "swarm-study",
        help="run the robot-level study: PVM, CPVM, S-CPVM, CS-CPVM in the Kilobot world",
        description=(
            "Runs every algorithm under every condition (distance noise mm : message success), "
            "100 runs of 30 robots, 500 s on the parabolic well (1500 s on Rastrigin); writes "
            "runs.parquet, samples.parquet, summary.csv, summary.md and figures/ under --out "
            "(made if missing; those files are replaced, others left alone), and each finished "
            "chunk of runs under --out/parts: the same command again computes only the chunks "
            "missing (a folder of other settings is refused)."
        ),
    )
    parser.add_argument("--out", required=True, type=Path, help="output folder")
    parser.add_argument("--field", choices=["parabolic", "rastrigin"], default="parabolic")
    parser.add_argument(
        "--algorithms",
        default=None,
        help="comma-separated (default: all four, or none when --program is given)",
    )
    parser.add_argument(
        "--program",
        action="append",
        default=[],
        metavar="FILE.c",
        help="a C program to study too, run from its source by the native runtime "
        "(e.g. firmware/cs_cpvm.c); repeatable",
    )
    parser.add_argument(
        "--conditions",
        type=conditions,
        default="0:1.0,10:1.0,0:0.8,10:0.8",
        help="comma-separated NOISE_MM:MSG_SUCCESS pairs (default: the four headline conditions)",
    )
    parser.add_argument("--robots", type=integer(1, MAX_WORLD_ROBOTS), default=30)
    parser.add_argument(
        "--runs", type=positive_int, default=None, help="runs per algorithm and condition (100)"
    )
    parser.add_argument(
        "--duration", type=positive_seconds, default=None, help="seconds (500 / 1500)"
    )
    parser.add_argument("--seed", type=seed, default=0)
    parser.add_argument("--preset", choices=["thesis", "kilobot"], default="thesis")
    parser.add_argument(
        "--transmitters",
        choices=["all", "uid0"],
        default="all",
        help="uid0: only uid 0 transmits, as the published code",
    )
    parser.add_argument(
        "--classify",
        choices=["tick", "step"],
        default="tick",
        help="measurement classes every tick or once per step",
    )
    parser.add_argument("--quick", action="store_true", help="smoke test: 4 runs of 40 s")
    add_executor_options(parser)
    parser.set_defaults(handler=run)


def parse_algorithms(text: str) -> tuple[str, ...]:
    """Algorithm names from a comma list, with a did-you-mean for a wrong one."""
    from sim_backend.controllers.pvm import ALGORITHMS

    names = tuple(part.strip().lower() for part in text.split(",") if part.strip())
    for name in names:
        if name not in ALGORITHMS:
            close = difflib.get_close_matches(name, ALGORITHMS, n=1)
            hint = (
                f" (did you mean {close[0]!r}?)"
                if close
                else f" (choose from {', '.join(ALGORITHMS)})"
            )
            raise StudyOptionError(f"--algorithms: unknown algorithm {name!r}{hint}")
    if not names:
        raise StudyOptionError("--algorithms: no algorithm given")
    return names


def conditions(text: str) -> tuple[tuple[float, float], ...]:
    """An argparse ``type=``: NOISE_MM:MSG_SUCCESS pairs (noise >= 0, success in 0..1)."""
    pairs = []
    for part in (p.strip() for p in text.split(",") if p.strip()):
        noise, sep, success = part.partition(":")
        try:
            if not sep:
                raise argparse.ArgumentTypeError
            pairs.append((non_negative_float(noise), probability(success)))
        except argparse.ArgumentTypeError:
            raise argparse.ArgumentTypeError(
                f"{part!r} is not NOISE_MM:MSG_SUCCESS with noise >= 0 and success in 0..1"
            ) from None
    if not pairs:
        raise argparse.ArgumentTypeError("no condition given")
    return tuple(pairs)


def parse_programs(paths: list[str]) -> tuple[str, ...]:
    """C program paths from --program (each must be an existing .c file)."""
    from pathlib import Path

    programs = []
    for text in paths:
        path = Path(text).expanduser()
        if path.suffix != ".c" or not path.is_file():
            raise StudyOptionError(f"--program: {text} is not a C program file (FILE.c)")
        programs.append(str(path.resolve()))
    return tuple(programs)


def build_config(args: argparse.Namespace):
    """The StudyConfig the options ask for."""
    from sim_backend.study.config import Condition, StudyConfig
    from station.options import build_model

    programs = parse_programs(args.program)
    if args.algorithms is not None:
        algorithms = parse_algorithms(args.algorithms)
    else:
        algorithms = () if programs else parse_algorithms("pvm,cpvm,s-cpvm,cs-cpvm")

    runs = args.runs if args.runs is not None else (QUICK["runs"] if args.quick else 100)
    duration = (
        args.duration
        if args.duration is not None
        else (QUICK["duration_s"] if args.quick else None)
    )
    values = dict(
        algorithms=algorithms,
        programs=programs,
        conditions=tuple(
            Condition(distance_noise=noise, msg_success=success)
            for noise, success in args.conditions
        ),
        field=args.field,
        robots=args.robots,
        runs=runs,
        duration_s=duration,
        seed=args.seed,
        preset=args.preset,
        transmitters=args.transmitters,
        classify=args.classify,
    )
    return build_model(StudyConfig, values, options=OPTIONS)


def run(args: argparse.Namespace) -> int:
    """Run the study and write its outputs; a first Ctrl-C ends it at the next sample and
    writes the finished runs (exit 130), a second stops at once."""
    from tqdm import tqdm

    from sim_backend.study.output import write_outputs
    from sim_backend.study.runner import (
        RESULT_TABLES,
        finished_robot_ticks,
        run_study,
        total_robot_ticks,
    )
    from station.executors import make_executor, study_parts
    from station.interrupts import EXIT_INTERRUPTED, StopRequest
    from station.outputs import prepare_output_dir

    config = build_config(args)
    executor = make_executor(args)
    out = prepare_output_dir(args.out, "--out")
    store = study_parts(out, config, RESULT_TABLES)
    with (
        executor,
        StopRequest("writing the runs finished so far") as stop,
        tqdm(
            total=total_robot_ticks(config),
            initial=finished_robot_ticks(config, store),
            unit="robot-ticks",
            unit_scale=True,
            desc="swarm-study",
            file=sys.stderr,
            disable=None,
        ) as bar,
    ):
        result = run_study(config, bar.update, stop, executor=executor, store=store)
    if result is None:
        print(
            "kilostation swarm-study: interrupted before any run finished; nothing written",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    written = write_outputs(result, config, out)
    print(f"swarm-study: wrote {len(written)} files under {out}")
    if not result.complete:
        print(
            f"kilostation swarm-study: interrupted; kept {result.runs_finished} of "
            f"{result.runs_total} runs in {out} (summary and figures cover those)",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    return 0

"""``kilostation swarm-study``: the thesis's four controllers and RW-PVM under the thesis's
conditions, and (``--robustness``) against the swarm's motor spread."""

from __future__ import annotations

import argparse
import difflib
import math
import sys
from pathlib import Path

from station.apps.executors import add_executor_options
from station.apps.options import (
    DEFAULT_SEED,
    MAX_WORLD_ROBOTS,
    integer,
    non_negative_float,
    positive_int,
    positive_seconds,
    probability,
    seed,
)
from station.errors import StationError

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
    "count": "--count",
    "rw_weights": "--rw-weights",
}


class StudyOptionError(StationError):
    """A swarm-study option is wrong (the message names the option and value)."""


def register(subparsers) -> None:
    """Add the ``swarm-study`` subcommand."""
    parser = subparsers.add_parser(
        "swarm-study",
        help="run the robot-level study: PVM, CPVM, S-CPVM, CS-CPVM, RW-PVM in the Kilobot world",
        description=(
            "Runs every algorithm under every condition (distance noise mm : message success), "
            "100 runs of 30 robots, 500 s on the parabolic well (1500 s on Rastrigin); writes "
            "runs.parquet, samples.parquet, summary.csv, summary.md and figures/ under --out "
            "(made if missing; those files are replaced, others left alone), and each finished "
            "chunk of runs under --out/parts: the same command again computes only the chunks "
            "missing (a folder of other settings is refused). "
            "With --world or --kilombo the study runs in that file's world (its robots, seed, "
            "duration and, without --conditions, its noise and message success); an option "
            "given on the command line wins over the file. --sensitivity reruns the study "
            "switching one rule at a time between our rules and Kilombo's and writes "
            "sensitivity.csv and sensitivity.md (each variant's chunks under "
            "--out/variants/NAME/parts, resumed the same way). --robustness reruns the study "
            "at each motor spread and writes summary.md, robustness.csv and "
            "figures/robustness.png (each spread's chunks under --out/spreads/sNN/parts)."
        ),
    )
    parser.add_argument("--out", required=True, type=Path, help="output folder")
    parser.add_argument(
        "--field",
        choices=["parabolic", "rastrigin", "moving", "events", "rosenbrock"],
        default=None,
        help="default: parabolic (moving, events, rosenbrock: the world file's light.events "
        "or light.rosenbrock, else their defaults)",
    )
    parser.add_argument(
        "--algorithms",
        default=None,
        help="comma-separated: pvm, cpvm, s-cpvm, cs-cpvm, rw-pvm (default: the thesis's four, "
        "or none when --program is given)",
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
        default=None,
        help="comma-separated NOISE_MM:MSG_SUCCESS pairs (default: the four headline "
        "conditions, or a world file's own)",
    )
    parser.add_argument(
        "--robots",
        type=integer(1, MAX_WORLD_ROBOTS),
        default=None,
        help="default 30 (or the file's)",
    )
    parser.add_argument(
        "--runs", type=positive_int, default=None, help="runs per algorithm and condition (100)"
    )
    parser.add_argument(
        "--duration",
        type=positive_seconds,
        default=None,
        help="seconds (500 / 1500, or the file's)",
    )
    parser.add_argument(
        "--seed", type=seed, default=None, help=f"default {DEFAULT_SEED} (or the file's)"
    )
    parser.add_argument(
        "--preset",
        choices=["thesis", "kilobot", "kilombo"],
        default=None,
        help="thesis (default) or kilobot: our rules; kilombo: Kilombo's rules",
    )
    parser.add_argument("--world", type=Path, default=None, help="world configuration (TOML)")
    parser.add_argument(
        "--kilombo", type=Path, default=None, help="import a kilombo.json as the world"
    )
    parser.add_argument(
        "--kilombo-bots",
        type=Path,
        default=None,
        help="with --kilombo: Kilombo's bots file (its -b), the robots' start poses",
    )
    parser.add_argument(
        "--sensitivity",
        action="store_true",
        help="switch one rule at a time to the other rule set's and tabulate the success rates",
    )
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
    parser.add_argument(
        "--count",
        choices=["loops", "ticks"],
        default="loops",
        help="success counters advance once per loop (default) or by kilo_ticks elapsed",
    )
    parser.add_argument(
        "--rw-weights",
        type=rw_weights,
        default=None,
        metavar="M,C,S",
        help="RW-PVM's roulette weights: momentum, cognitive, social (default: the "
        "controller's, see README); not negative, not all 0",
    )
    parser.add_argument(
        "--robustness",
        type=spreads,
        default=None,
        metavar="PCT,...",
        help="rerun the study at each motor spread (percent, 0 <= s < 100): every robot's "
        "speed and pivot-rate factors uniform in [1 - s, 1 + s], uncalibrated",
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


def rw_weights(text: str) -> tuple[float, float, float]:
    """An argparse ``type=``: three comma-separated weights, none negative, not all 0."""
    parts = [p.strip() for p in text.split(",")]
    try:
        weights = tuple(float(p) for p in parts)
    except ValueError:
        weights = ()
    if len(weights) != 3 or not all(math.isfinite(w) for w in weights):
        raise argparse.ArgumentTypeError(f"{text!r} is not three weights M,C,S")
    if min(weights) < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: a weight is negative")
    if sum(weights) <= 0:
        raise argparse.ArgumentTypeError(f"{text!r}: the weights sum to 0")
    return weights  # type: ignore[return-value]


def spreads(text: str) -> tuple[float, ...]:
    """An argparse ``type=``: motor spreads in percent (0 <= s < 100), as fractions."""
    values = []
    for part in (p.strip() for p in text.split(",") if p.strip()):
        try:
            pct = float(part)
        except ValueError:
            pct = math.nan
        if not 0 <= pct < 100:
            raise argparse.ArgumentTypeError(
                f"{part!r} is not a motor spread in percent (0 <= spread < 100)"
            )
        values.append(pct / 100.0)
    if not values:
        raise argparse.ArgumentTypeError("no spread given")
    return tuple(dict.fromkeys(values))


HEADLINE = "0:1.0,10:1.0,0:0.8,10:0.8"


def build_config(args: argparse.Namespace):
    """The StudyConfig the options ask for: a world file's settings, then the options given."""
    from sim_backend.controllers.pvm import DEFAULT_WEIGHTS, THESIS_ALGORITHMS
    from sim_backend.study.config import Condition, StudyConfig
    from station.apps.options import build_model
    from station.apps.worlds import base_world

    programs = parse_programs(args.program)
    if args.algorithms is not None:
        algorithms = parse_algorithms(args.algorithms)
    else:
        algorithms = () if programs else parse_algorithms(",".join(THESIS_ALGORITHMS))
    has_file = bool(args.world or args.kilombo)
    world, file_duration, source = base_world(
        args.world, args.kilombo, args.preset, args.kilombo_bots
    )
    check_program_steps(world, programs, source)
    runs = args.runs if args.runs is not None else (QUICK["runs"] if args.quick else 100)
    duration = args.duration
    if duration is None:
        duration = QUICK["duration_s"] if args.quick else file_duration
    if args.conditions is not None or not has_file:
        pairs = args.conditions if args.conditions is not None else conditions(HEADLINE)
        study_conditions = tuple(
            Condition(distance_noise=noise, msg_success=success) for noise, success in pairs
        )
    else:
        study_conditions = (
            Condition(
                distance_noise=world.comms.distance_noise_mm, msg_success=world.comms.msg_success
            ),
        )
    field = args.field
    if field is None:
        field = world.light.field if has_file else "parabolic"
        if field == "image":
            raise StudyOptionError(
                f"{args.world or args.kilombo}: light.field {field!r}: the study runs on the "
                "parabolic, rastrigin, moving, events or rosenbrock field (choose with --field)"
            )
    values = dict(
        algorithms=algorithms,
        programs=programs,
        conditions=study_conditions,
        field=field,
        robots=args.robots if args.robots is not None else world.robots if has_file else 30,
        runs=runs,
        duration_s=duration,
        seed=args.seed if args.seed is not None else world.seed if has_file else DEFAULT_SEED,
        preset=None,
        world=world,
        transmitters=args.transmitters,
        classify=args.classify,
        count=args.count,
        rw_weights=args.rw_weights if args.rw_weights is not None else DEFAULT_WEIGHTS,
    )
    # A value the file gave is named by its key after the file, not by an option not typed.
    typed = {"robots": args.robots, "seed": args.seed, "duration_s": args.duration}
    options = {
        field: option
        for field, option in OPTIONS.items()
        if not (has_file and field in typed and typed[field] is None)
    }
    return build_model(StudyConfig, values, options=options, source=source)


def check_program_steps(world, programs: tuple[str, ...], source: str | None) -> None:
    """C programs run one loop per kilo_tick: refuse a world whose step is not one tick."""
    from sim_backend.world.rules import resolve_rules

    rules = resolve_rules(world)
    if programs and not rules.one_loop_per_tick:
        raise StudyOptionError(
            f"--program: {source or 'the world'}: a time step of {rules.time_step_s} s is "
            f"{rules.ticks_per_step:.6g} kilo_ticks per step, and a C program runs one loop "
            "per kilo_tick: give a time step of one tick (timeStep 1/31 = 0.03225806451612903)"
        )


def run(args: argparse.Namespace) -> int:
    """Run the study and write its outputs; a first Ctrl-C ends it at the next sample and
    writes the finished runs (exit 130), a second stops at once, keeping the finished chunks
    and writing no summary (an earlier one is removed: it would describe fewer runs)."""
    from sim_backend.study.output import remove_outputs
    from sim_backend.study.runner import RESULT_TABLES, finished_runs
    from station.apps.executors import make_executor, stopped_at_once, study_parts
    from station.outputs import prepare_output_dir

    config = build_config(args)
    check_fits(config, args)
    executor = make_executor(args)
    out = prepare_output_dir(args.out, "--out")
    if args.sensitivity and args.robustness:
        raise StudyOptionError("--sensitivity and --robustness: choose one")
    if args.sensitivity:
        return run_sensitivity_table(config, out, executor)
    if args.robustness:
        return run_robustness_table(config, args.robustness, out, executor)
    store = study_parts(out, config, RESULT_TABLES)
    try:
        return run_and_write(config, out, executor, store)
    except KeyboardInterrupt:
        total = len(config.entries) * len(config.conditions) * config.runs
        kept = finished_runs(config, store)
        return stopped_at_once("swarm-study", out, kept, total, remove_outputs)


def run_and_write(config, out: Path, executor, store) -> int:
    """The chunks missing from ``store`` on ``executor`` under a StopRequest, then the outputs
    of every finished chunk under ``out``; exit status 0, or 130 when interrupted."""
    from sim_backend.study.output import write_outputs
    from sim_backend.study.runner import finished_robot_ticks, run_study, total_robot_ticks
    from station.apps.executors import writing_outputs
    from station.apps.progress import interrupted, long_work

    with (
        executor,
        long_work(
            "swarm-study",
            total=total_robot_ticks(config),
            initial=finished_robot_ticks(config, store),
            unit="robot-ticks",
            unit_scale=True,
            stopping="writing the runs finished so far",
        ) as work,
    ):
        result = run_study(config, work.update, work.stop, executor=executor, store=store)
    if result is None:
        return interrupted("swarm-study", "no run had finished; nothing written")
    with writing_outputs(out):
        written = write_outputs(result, config, out)
    print(f"swarm-study: wrote {len(written)} files under {out}")
    if not result.complete:
        return interrupted(
            "swarm-study",
            f"kept {result.runs_finished} of {result.runs_total} runs in {out} (summary and "
            "figures cover those)",
        )
    return 0


def check_fits(config, args: argparse.Namespace) -> None:
    """Refuse, before any work, a study that would not fit in this machine's memory."""
    from sim_backend.study.footprint import study_footprint
    from station.apps.memory import check_memory, local_workers

    check_memory(
        study_footprint(config, local_workers(args)).total,
        f"swarm-study of {config.runs} runs x {config.robots} robots",
        "--runs or --robots",
    )


def run_sensitivity_table(config, out, executor) -> int:
    """The sensitivity table of ``config`` under ``out`` on ``executor``, rewritten as each
    variant finishes; an interruption keeps the finished variants (and their chunks)."""
    from sim_backend.study.sensitivity import (
        finished_sensitivity_ticks,
        run_sensitivity,
        total_sensitivity_ticks,
        write_sensitivity,
    )
    from station.apps.executors import writing_outputs
    from station.apps.progress import interrupted, long_work

    head_start = finished_sensitivity_ticks(config, out)  # refuses other settings up front
    with (
        executor,
        long_work(
            "swarm-study --sensitivity",
            total=total_sensitivity_ticks(config),
            initial=head_start,
            unit="robot-ticks",
            unit_scale=True,
            stopping="writing the variants finished so far",
        ) as work,
        writing_outputs(out),
    ):
        result = run_sensitivity(
            config,
            progress=work.update,
            finished=lambda partial: write_sensitivity(partial, config, out),
            stop=work.stop,
            executor=executor,
            out=out,
        )
    if result is None:
        return interrupted("swarm-study", "no variant had finished; nothing written")
    with writing_outputs(out):
        written = write_sensitivity(result, config, out)
    print(f"swarm-study: wrote {len(written)} files under {out} (sensitivity.md, sensitivity.csv)")
    if not result.complete:
        return interrupted("swarm-study", f"kept {len(result.results)} finished variants in {out}")
    return 0


def run_robustness_table(config, spreads, out, executor) -> int:
    """The robustness study of ``config`` at ``spreads`` under ``out`` on ``executor``; an
    interruption keeps the finished spreads (and their chunks)."""
    from tqdm import tqdm

    from sim_backend.study.robustness import (
        finished_robustness_ticks,
        run_robustness,
        total_robustness_ticks,
        write_robustness,
    )
    from station.apps.interrupts import EXIT_INTERRUPTED, StopRequest

    head_start = finished_robustness_ticks(config, spreads, out)  # refuses other settings
    with (
        executor,
        StopRequest("writing the spreads finished so far") as stop,
        tqdm(
            total=total_robustness_ticks(config, spreads),
            initial=head_start,
            unit="robot-ticks",
            unit_scale=True,
            desc="swarm-study --robustness",
            file=sys.stderr,
            disable=None,
        ) as bar,
    ):
        result = run_robustness(config, spreads, bar.update, stop, executor=executor, out=out)
    if result is None:
        print(
            "kilostation swarm-study: interrupted before any spread finished; nothing written",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    written = write_robustness(result, config, out)
    print(f"swarm-study: wrote {len(written)} files under {out} (summary.md, robustness.csv)")
    if not result.complete:
        print(
            f"kilostation swarm-study: interrupted; kept {len(result.results)} finished "
            f"spreads in {out}",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    return 0

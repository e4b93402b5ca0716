"""``kilostation trial match``: a trial on the real (or virtual) swarm, simulated N times from the
same start, and the two compared."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from station.apps.options import (
    MAX_SECONDS,
    add_detector_option,
    add_programs_option,
    add_swarm_options,
    integer,
    number,
)

REAL_BACKENDS = ("virtual", "real")
DEFAULT_RUNS = 50
offset_seconds = number(-MAX_SECONDS, MAX_SECONDS, unit="seconds")
ensemble_runs = integer(2, what="a number of simulated runs")  # the baseline needs two
# Options that reach a swarm: a match recomputed from a kept run takes none of them.
SWARM_OPTIONS = ("real", "lab", "port", "camera", "calibration", "roster", "time_scale")


def register_match(actions) -> None:
    """Add ``trial match`` to the ``trial`` actions."""
    parser = actions.add_parser(
        "match",
        help="a real trial against N simulated runs of it: DIR/match.json, report.md, match.rrd",
        description=(
            "Run the spec's trial on the real swarm (or a virtual lab) into DIR/real "
            "(trajectory.parquet, trial.rrd, summary.json), simulate the same program, field "
            "and disturbances --runs times from each robot's first tracked pose (batched in "
            "one world) into DIR/ensemble/trajectory.parquet, and compare them on one clock "
            "(t = 0 at RUN): DIR/match.json (every number), DIR/report.md with DIR/figures, "
            "DIR/match.rrd (real and simulated side by side). Prints the headline, agree or "
            "disagree, and why. Ctrl-C keeps the real run; --real-from recomputes the match "
            "from a kept run without touching the swarm."
        ),
    )
    parser.add_argument("spec", type=Path, help="trial spec (TOML)")
    parser.add_argument(
        "--real",
        choices=REAL_BACKENDS,
        default=None,
        metavar="|".join(REAL_BACKENDS),
        help="where the real run happens (not with --real-from)",
    )
    parser.add_argument("--out", required=True, type=Path, help="output folder")
    add_swarm_options(
        parser, "lab seconds per wall second (virtual: the lab started for the trial)"
    )
    parser.add_argument(
        "--runs",
        type=ensemble_runs,
        default=DEFAULT_RUNS,
        help=f"simulated runs in the ensemble (default {DEFAULT_RUNS})",
    )
    parser.add_argument(
        "--offset-s",
        type=offset_seconds,
        default=0.0,
        help="how much later the real run started than its RUN says (s; default 0)",
    )
    parser.add_argument(
        "--real-from",
        type=Path,
        default=None,
        metavar="DIR",
        help="recompute from a kept real run (a trial run's folder or a match's)",
    )
    add_programs_option(parser)
    parser.add_argument(
        "--profiles",
        type=Path,
        default=None,
        metavar="LAB",
        help="simulate the robots as a lab's calibration measured them (LAB/profiles/<uid>.json; "
        "robots without one, and the default: the spec's motion preset)",
    )
    add_detector_option(parser)
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Check everything, then the real run (or the kept one), the ensemble and the comparison."""
    from sim_backend.programs import load_registry
    from station.procedures.trials.ensemble import simulator_bundle
    from station.procedures.trials.runner import check_trial_inputs
    from station.procedures.trials.spec import load_trial_spec

    spec = load_trial_spec(args.spec)
    registry = load_registry(args.programs)
    check_trial_inputs(spec, registry)
    simulator_bundle(spec, registry)  # a program the simulator cannot run: before any work
    if args.profiles is not None:
        from station.procedures.trials.profiles import load_lab_profiles

        args.profiles = load_lab_profiles(args.profiles)
    if args.real_from is not None:
        return match_kept_run(args, spec, registry)
    return match_live_run(args, spec, registry)


def match_kept_run(args: argparse.Namespace, spec, registry) -> int:
    """``--real-from``: the match of a kept real run, no swarm touched."""
    from station.apps.options import OptionError
    from station.outputs import prepare_output_dir
    from station.procedures.trials.match import (
        find_real_run,
        keep_real_run,
        read_real_run,
        spec_differences,
    )

    given = [f"--{name.replace('_', '-')}" for name in SWARM_OPTIONS if getattr(args, name)]
    given += ["--detector"] if args.detector != "auto" else []
    if given:
        raise OptionError(
            f"{', '.join(given)} cannot be used with --real-from (the real run is read, not run)"
        )
    real = read_real_run(find_real_run(args.real_from))
    out = prepare_output_dir(args.out, "--out")
    real = keep_real_run(real, out)
    differs = spec_differences(spec, real)
    if differs:
        print(
            f"warning: {args.spec} differs from the spec the kept run ran in: {', '.join(differs)}",
            file=sys.stderr,
        )
    return finish_match(spec, real, out, args.runs, registry, args.offset_s, args.profiles)


def match_live_run(args: argparse.Namespace, spec, registry) -> int:
    """``--real virtual|real``: the real run on the backend, then the match."""
    from station.apps.options import OptionError, swarm_options
    from station.outputs import prepare_output_dir
    from station.procedures.trials.backends import open_trial_backend, read_trial_swarm
    from station.procedures.trials.match import clear_match_files
    from station.procedures.trials.warmup import warm_kernels

    if args.real is None:
        raise OptionError("give --real virtual|real, or --real-from DIR for a kept real run")
    swarm = read_trial_swarm(spec, args.real, **swarm_options(args))
    out = prepare_output_dir(args.out, "--out")
    warm_kernels(spec, registry)  # before a lab in this process films the trial
    backend = open_trial_backend(
        swarm, spec, registry=registry, program_paths=tuple(str(p) for p in args.programs)
    )
    clear_match_files(out)
    return matched_trial(backend, spec, out, registry, args.runs, args.offset_s, args.profiles)


def matched_trial(
    backend,
    spec,
    out: Path,
    registry,
    runs: int,
    offset_s: float,
    profiles=None,
    what: str = "trial match",
) -> int:
    """The real run on ``backend`` into ``out/real``, then the match (the simulated robots
    as ``profiles`` measured them, where given); EXIT_INTERRUPTED (130) when interrupted, the
    real run kept."""
    from station.apps.interrupts import EXIT_INTERRUPTED

    real = real_run(backend, spec, out, registry, what)
    if real is None:
        return EXIT_INTERRUPTED
    return finish_match(spec, real, out, runs, registry, offset_s, profiles, what)


def real_run(backend, spec, out: Path, registry, what: str = "trial match"):
    """The trial on ``backend`` (closed after it) into ``out/real``, the poses at RUN
    included; the kept run, or None when it was interrupted (said on stderr)."""
    from station.apps.commands.trial import report, run_with_progress
    from station.apps.interrupts import EXIT_INTERRUPTED
    from station.procedures.trials.match import REAL_DIR, read_real_run

    with backend:
        result = run_with_progress(
            backend, spec, out / REAL_DIR, registry, 0, f"{what} (real)", poses_at_run=True
        )
    if report(result, f"{what} (real)") == EXIT_INTERRUPTED:
        print(
            f"kilostation {what}: the real run is kept in {out / REAL_DIR}; compare what it "
            f"recorded with --real-from {out}",
            file=sys.stderr,
        )
        return None
    return read_real_run(out / REAL_DIR)


def finish_match(
    spec,
    real,
    out: Path,
    runs: int,
    registry,
    offset_s: float,
    profiles=None,
    what: str = "trial match",
) -> int:
    """The ensemble and the comparison of a real run; prints the summary and where the files
    are. Ctrl-C keeps the real run and what finished (EXIT_INTERRUPTED, however late)."""
    import signal

    from tqdm import tqdm

    from station.apps.interrupts import EXIT_INTERRUPTED, StopRequest
    from station.procedures.matching import summary_text
    from station.procedures.trials.match import ENSEMBLE_DIR, match_real_run
    from station.procedures.trials.trajectory import TRAJECTORY_FILE

    span = max(0.0, float(real.table["t_s"].max()) - offset_s)
    with (
        StopRequest(
            "stopping the simulated runs (the real run is kept)",
            signals=(signal.SIGINT, signal.SIGTERM),
        ) as request,
        tqdm(
            total=round(span, 1),
            unit="lab s",
            desc=f"{what} ({runs} simulated runs)",
            file=sys.stderr,
            disable=None,
        ) as bar,
    ):

        def progress(t_s: float) -> None:
            bar.update(round(min(t_s, span) - bar.n, 1))

        try:
            outcome = match_real_run(
                spec,
                real,
                out,
                runs=runs,
                registry=registry,
                offset_s=offset_s,
                profiles=profiles,
                stop=request,
                progress=progress,
            )
        except KeyboardInterrupt:
            outcome = None
    if outcome is None:
        ensemble = out / ENSEMBLE_DIR / TRAJECTORY_FILE
        done = f", the simulated runs in {ensemble}" if ensemble.is_file() else ""
        print(
            f"kilostation {what}: interrupted before the comparison; the real run is kept "
            f"in {real.folder}{done}; compare it with --real-from {out}",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    print(summary_text(outcome.result))
    start = outcome.start
    if start.missing:
        print(f"robots never tracked, left out: {', '.join(map(str, start.missing))}")
    print(
        f"{what}: {len(start.uid)} robots against {runs} simulated runs started at RUN from "
        f"their first tracked poses ({start.t_s:+.2f} s); wrote {outcome.files.json}, "
        f"{outcome.files.report.name} (figures in {out / 'figures'}), match.rrd; the real run "
        f"is in {out / 'real'}, the ensemble in {outcome.ensemble_path.parent}"
    )
    if outcome.files.recording is not None:
        print(f"open the recording: rerun {outcome.files.recording}")
    if request.requested:  # Ctrl-C came after the last safe point: everything is written
        print(
            f"kilostation {what}: interrupted once the match was written; all of it is kept",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    return 0

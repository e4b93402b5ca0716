"""``kilostation trial match``: a trial on the real (or virtual) swarm, simulated N times from the
same start, and the two compared."""

from __future__ import annotations

import argparse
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


def register(actions) -> None:
    """Add ``match`` to the ``trial`` actions (``station.apps.cli`` gives this module them)."""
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
        "default: the spec's sim.profiles; robots without one: the spec's motion preset)",
    )
    add_detector_option(parser)
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Check everything, then the real run (or the kept one), the ensemble and the comparison."""
    from sim_backend.programs import load_registry
    from station.procedures.trials.matched import MatchedSettings, check_matched_trial
    from station.procedures.trials.spec import load_trial_spec

    spec = load_trial_spec(args.spec)
    registry = load_registry(args.programs)
    check_matched_trial(spec, registry)  # before any work
    profiles = None
    if args.profiles is not None or spec.sim.profiles is not None:
        from station.procedures.trials.profiles import load_lab_profiles

        if args.profiles is not None:
            profiles = load_lab_profiles(args.profiles)
        else:  # a fitted spec names its lab (trial fit's FIT/trial.toml)
            profiles = load_lab_profiles(Path(spec.sim.profiles), "sim.profiles")
    settings = MatchedSettings(runs=args.runs, offset_s=args.offset_s, profiles=profiles)
    if args.real_from is not None:
        return match_kept_run(args, spec, registry, settings)
    return match_live_run(args, spec, registry, settings)


def match_kept_run(args: argparse.Namespace, spec, registry, settings) -> int:
    """``--real-from``: the match of a kept real run, no swarm touched."""
    from station.apps.options import OptionError
    from station.apps.trials import check_match_fits, matched_kept_run
    from station.outputs import prepare_output_dir
    from station.procedures.trials.matched import read_kept_run

    given = [f"--{name.replace('_', '-')}" for name in SWARM_OPTIONS if getattr(args, name)]
    given += ["--detector"] if args.detector != "auto" else []
    if given:
        raise OptionError(
            f"{', '.join(given)} cannot be used with --real-from (the real run is read, not run)"
        )
    kept = read_kept_run(args.real_from)  # a folder without a real run: before --out is made
    check_match_fits(spec, settings.runs, "trial match", "--runs", kept, settings.offset_s)
    out = prepare_output_dir(args.out, "--out")
    return matched_kept_run(
        spec, kept, out, registry, settings, "trial match", spec_name=str(args.spec)
    )


def match_live_run(args: argparse.Namespace, spec, registry, settings) -> int:
    """``--real virtual|real``: the real run on the backend, then the match."""
    from station.apps.options import OptionError, swarm_options
    from station.apps.trials import check_match_fits, matched_trial
    from station.outputs import prepare_output_dir
    from station.procedures.trials.backends import open_trial_backend, read_trial_swarm
    from station.procedures.trials.warmup import warm_kernels

    if args.real is None:
        raise OptionError("give --real virtual|real, or --real-from DIR for a kept real run")
    check_match_fits(
        spec, settings.runs, "trial match", "--runs, or the spec's robots, duration_s or sample_hz"
    )
    swarm = read_trial_swarm(spec, args.real, **swarm_options(args))
    out = prepare_output_dir(args.out, "--out")
    warm_kernels(spec, registry)  # before a lab in this process films the trial
    backend = open_trial_backend(
        swarm, spec, registry=registry, program_paths=tuple(str(p) for p in args.programs)
    )
    with backend:
        return matched_trial(
            backend, spec, out, registry, settings, "trial match", release=backend.close
        )

"""``kilostation trial run``: one trial from a spec on the sim, virtual or real backend
(``trial match``, in ``trial_match.py``, joins the ``trial`` actions through ``station.apps.cli``)."""

from __future__ import annotations

import argparse
from pathlib import Path

from station.apps.options import (
    add_backend_option,
    add_detector_option,
    add_programs_option,
    add_swarm_options,
    non_negative_int,
)


def register(subparsers) -> None:
    """Add the ``trial`` subcommand and its ``run`` action (``match`` is added to its actions)."""
    parser = subparsers.add_parser(
        "trial",
        help="trials from a spec on any backend, and matched real and simulated trials",
        description="Trials from a trial spec (TOML) on the sim, virtual or real backend; "
        "a real trial matched against simulated runs of it.",
    )
    actions = parser.add_subparsers(
        dest="trial_action", metavar="ACTION", required=True, parser_class=type(parser)
    )
    run_parser = actions.add_parser(
        "run",
        help="run one trial: DIR/trajectory.parquet, DIR/trial.rrd, DIR/summary.json",
        description=(
            "Upload the spec's program (if it asks), broadcast its start commands, observe "
            "the swarm for its duration, broadcast its end commands. Writes "
            "DIR/trajectory.parquet (run, t_s, tick, uid, x_mm, y_mm, theta_rad, state, and "
            "light, led where known), DIR/trial.rrd and DIR/summary.json (successes, times "
            "to success, final distances to the field's minimum). Ctrl-C or an error pauses "
            "the robots, stops the broadcast and keeps what was recorded."
        ),
    )
    run_parser.add_argument("spec", type=Path, help="trial spec (TOML)")
    add_backend_option(run_parser, "where the trial runs")
    run_parser.add_argument("--out", required=True, type=Path, help="output folder")
    add_swarm_options(
        run_parser,
        "lab seconds per wall second (virtual: the lab started for the trial; sim: paced)",
    )
    add_programs_option(run_parser)
    run_parser.add_argument(
        "--tracked",
        action="store_true",
        help="sim: observe through the virtual camera and the tracker",
    )
    run_parser.add_argument(
        "--profiles",
        type=Path,
        default=None,
        metavar="LAB",
        help="sim: robots as a lab's calibration measured them (LAB/profiles/<uid>.json)",
    )
    run_parser.add_argument(
        "--run", type=non_negative_int, default=0, help="run number written to every row"
    )
    add_detector_option(run_parser)
    run_parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Open the backend, run the trial, report; 130 if interrupted."""
    from sim_backend.programs import load_registry
    from station.apps.options import swarm_options
    from station.apps.trials import report, run_with_progress
    from station.outputs import prepare_output_dir
    from station.procedures.trials.backends import open_trial_backend, read_trial_swarm
    from station.procedures.trials.profiles import load_lab_profiles
    from station.procedures.trials.runner import check_trial_inputs
    from station.procedures.trials.spec import load_trial_spec

    spec = load_trial_spec(args.spec)
    swarm = read_trial_swarm(
        spec, args.backend, **swarm_options(args), tracked=args.tracked, profiles=args.profiles
    )
    registry = load_registry(args.programs)
    check_trial_inputs(spec, registry)  # a bad program, light map or roster: before any work
    if args.profiles is not None:
        load_lab_profiles(args.profiles)
    out = prepare_output_dir(args.out, "--out")
    backend = open_trial_backend(
        swarm, spec, registry=registry, program_paths=tuple(str(p) for p in args.programs)
    )
    with backend:
        result = run_with_progress(backend, spec, out, registry, args.run, "trial run")
    return report(result, "trial run")


def check_profiles(backend: str, lab: Path) -> None:
    """``--profiles``: for the sim backend only, and a lab folder whose profiles all read."""
    from station.apps.options import OptionError
    from station.procedures.trials.profiles import load_lab_profiles

    if backend != "sim":
        raise OptionError(f"--profiles is for the sim backend, not the {backend} backend")
    load_lab_profiles(lab)

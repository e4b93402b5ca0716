"""``kilostation sim run``: one simulated trial -> trajectory.parquet, trial.rrd, summary.json.

This is ``trial run --backend sim`` with the world given by options (or a world file, or a
kilombo.json) instead of a trial spec: the options become a spec and the same runner runs it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from station.apps.options import (
    MAX_WORLD_ROBOTS,
    integer,
    non_negative_mm,
    positive_int,
    positive_seconds,
    probability,
    seed,
)

DEFAULT_DURATION_S = 60.0
# World fields -> the option that overrides them (options win over --world and --kilombo).
WORLD_OPTIONS = {
    "robots": "--robots",
    "seed": "--seed",
    "light.field": "--field",
    "light.image_path": "--light-map",
    "comms.distance_noise_mm": "--distance-noise",
    "comms.msg_success": "--msg-success",
}


def register(subparsers) -> None:
    """Add the ``sim`` subcommand and its ``run`` action."""
    parser = subparsers.add_parser(
        "sim",
        help="simulated Kilobot trials",
        description="Simulated Kilobot trials in the world of the robot-level study.",
    )
    actions = parser.add_subparsers(
        dest="sim_action", metavar="ACTION", required=True, parser_class=type(parser)
    )
    run_parser = actions.add_parser(
        "run",
        help="run one trial: DIR/trajectory.parquet, DIR/trial.rrd, DIR/summary.json",
        description=(
            "Runs one trial of a controller (PVM family, or any program: --program NAME or a "
            "C source file) on the sim backend, as `trial run "
            "--backend sim` does from a spec, and writes DIR/trajectory.parquet (run, t_s, "
            "tick, uid, x_mm, y_mm, theta_rad, state, light), DIR/trial.rrd (Rerun: field, "
            "robots by state, trails, swarm best light) and DIR/summary.json; DIR is made if "
            "missing and those files are replaced. Options override --world and --kilombo."
        ),
    )
    run_parser.add_argument("--out", required=True, type=Path, help="output folder DIR")
    run_parser.add_argument(
        "--algorithm",
        choices=["pvm", "cpvm", "s-cpvm", "cs-cpvm", "rw-pvm"],
        default=None,
        help="a thesis controller or rw-pvm, simulated in Python (default s-cpvm)",
    )
    run_parser.add_argument(
        "--program",
        default=None,
        metavar="NAME|FILE.c",
        help="a registered program (see `programs list`), or a C program run from its source, "
        "e.g. firmware/cs_cpvm.c",
    )
    run_parser.add_argument(
        "--field",
        choices=["parabolic", "rastrigin", "image", "moving", "events", "rosenbrock"],
        default=None,
        help="default: parabolic (or the world file's); moving, events, rosenbrock take the "
        "world file's light.events or light.rosenbrock, else their defaults",
    )
    run_parser.add_argument(
        "--light-map", type=Path, default=None, help="grey-scale image for --field image"
    )
    run_parser.add_argument(
        "--robots",
        type=integer(1, MAX_WORLD_ROBOTS),
        default=None,
        help="default 30 (or the world file's)",
    )
    run_parser.add_argument(
        "--duration",
        type=positive_seconds,
        default=None,
        help=f"seconds (default: the kilombo file's simulationTime, else {DEFAULT_DURATION_S:g})",
    )
    run_parser.add_argument("--seed", type=seed, default=None)
    run_parser.add_argument(
        "--preset",
        choices=["thesis", "kilobot", "kilombo"],
        default=None,
        help="thesis or kilobot (our rules) or kilombo (Kilombo's rules; a --kilombo file's default)",
    )
    run_parser.add_argument("--distance-noise", type=non_negative_mm, default=None, help="mm")
    run_parser.add_argument("--msg-success", type=probability, default=None, help="0..1")
    run_parser.add_argument("--transmitters", choices=["all", "uid0"], default="all")
    run_parser.add_argument(
        "--classify",
        choices=["tick", "step"],
        default="tick",
        help="measurement classes every tick (the published code) or once per step",
    )
    run_parser.add_argument("--world", type=Path, default=None, help="world configuration (TOML)")
    run_parser.add_argument(
        "--kilombo", type=Path, default=None, help="import a kilombo.json as the world"
    )
    run_parser.add_argument(
        "--sample-every", type=positive_int, default=4, help="ticks between trajectory samples"
    )
    run_parser.set_defaults(handler=run)


def build_world_config(args: argparse.Namespace):
    """The world and the trial's duration (s): a TOML or kilombo.json file under --preset,
    then the options."""
    from sim_backend.world.config import WorldConfig
    from station.apps.options import build_model
    from station.apps.worlds import base_world

    config, file_duration, source = base_world(args.world, args.kilombo, args.preset)
    duration = file_duration if file_duration is not None else DEFAULT_DURATION_S
    if args.duration is not None:
        duration = args.duration
    data = config.model_dump()
    overrides = {
        "robots": args.robots,
        "seed": args.seed,
        "light.field": args.field,
        "light.image_path": None if args.light_map is None else str(args.light_map),
        "comms.distance_noise_mm": args.distance_noise,
        "comms.msg_success": args.msg_success,
    }
    given = {}
    for key, value in overrides.items():
        if value is not None:
            *tables, name = key.split(".")
            target = data
            for table in tables:
                target = target[table]
            target[name] = value
            given[key] = WORLD_OPTIONS[key]
    return build_model(WorldConfig, data, options=given, source=source), duration


def trial_spec(args: argparse.Namespace, config, duration: float, program=None):
    """The trial ``sim run`` asks for, as a spec: the world's robots (uids 0..n-1), field and
    disturbances, the program and its options, RUN at the start, a sample every N ticks, for
    the duration in whole ticks."""
    from sim_backend.world.config import DEFAULT_EVENTS, DEFAULT_MOVING, TICKS_PER_SECOND
    from station.procedures.trials.spec import trial_spec_from_dict

    light = config.light
    field = {"kind": light.field, "image_scale": light.image_scale}
    if light.field == "image":
        field["image"] = light.image_path
    if light.field in ("moving", "events"):
        default = DEFAULT_MOVING if light.field == "moving" else DEFAULT_EVENTS
        field["events"] = [event.model_dump() for event in light.events or default]
    if light.field == "rosenbrock":
        field["rosenbrock"] = light.rosenbrock.model_dump()
    formation = config.formation
    return trial_spec_from_dict(
        {
            "program": program.name if program else args.algorithm or "s-cpvm",
            "duration_s": max(1, round(duration * TICKS_PER_SECOND)) / TICKS_PER_SECOND,
            "sample_hz": TICKS_PER_SECOND / args.sample_every,
            "seed": config.seed,
            "robots": {"uids": list(range(config.robots))},
            "arena": config.arena.model_dump(),
            "field": field,
            "placement": {
                "kind": formation.kind,
                "spacing_mm": formation.spacing_mm,
                "radius_mm": formation.radius_mm,
            },
            "start": [{"command": "run", "duration_s": 0.0}],
            "end": [{"command": "pause", "duration_s": 0.0}],
            "sim": {
                "distance_noise_mm": config.comms.distance_noise_mm,
                "msg_success": config.comms.msg_success,
                "light_noise_sd": light.noise_sd,
                "motion_preset": config.motion.preset,
                "controller": controller_options(args, program),
            },
        },
        source="sim run options",
    )


PVM_CONTROLLERS = (
    "sim_backend.controllers.pvm:pvm_controller",
    "sim_backend.native.thesis:native_pvm_controller",
)


def controller_options(args: argparse.Namespace, bundle=None) -> dict:
    """The PVM options (--transmitters, --classify) for a thesis controller, none otherwise."""
    if bundle is not None and bundle.controller not in PVM_CONTROLLERS:
        return {}
    return {"transmitters": args.transmitters, "classify": args.classify}


def chosen_program(args: argparse.Namespace, registry):
    """The registry with the program --program or --algorithm names, and its bundle."""
    from station.errors import StationError

    if args.program and args.algorithm:
        raise StationError("--program and --algorithm both given: choose one")
    return registry.with_c_program(args.program or args.algorithm or "s-cpvm")


def run(args: argparse.Namespace) -> int:
    """Run one trial on the sim backend (``trial run --backend sim`` with these options)."""
    from sim_backend.programs import load_registry
    from station.apps.trials import check_trial_fits, report, run_with_progress
    from station.backend import read_swarm
    from station.outputs import prepare_output_dir
    from station.procedures.trials.backends import open_trial_backend
    from station.procedures.trials.runner import check_trial_inputs

    config, duration = build_world_config(args)
    registry, bundle = chosen_program(args, load_registry())
    spec = trial_spec(args, config, duration, bundle)
    check_trial_inputs(spec, registry)
    check_trial_fits(spec, config, "sim run", "--robots or --duration (or raise --sample-every)")
    out = prepare_output_dir(args.out, "--out")
    backend = open_trial_backend(read_swarm("sim"), spec, registry=registry, base_world=config)
    with backend:
        result = run_with_progress(backend, spec, out, registry, 0, "sim run")
    return report(result, "sim run")

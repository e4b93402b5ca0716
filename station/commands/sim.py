"""``kilostation sim run``: one simulated trial -> trajectory.parquet and trial.rrd."""

from __future__ import annotations

import argparse
import sys

FIELD_IMAGE_MM_PER_PX = 2.0
DEFAULT_DURATION_S = 60.0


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
        help="run one trial: DIR/trajectory.parquet and DIR/trial.rrd",
        description=(
            "Runs one trial of a controller (PVM family) and writes DIR/trajectory.parquet "
            "(run, t_s, tick, uid, x_mm, y_mm, theta_rad, state, light) and DIR/trial.rrd "
            "(Rerun: field, robots by state, trails, swarm best light)."
        ),
    )
    run_parser.add_argument("--out", required=True, help="output folder")
    run_parser.add_argument(
        "--algorithm", choices=["pvm", "cpvm", "s-cpvm", "cs-cpvm"], default="s-cpvm"
    )
    run_parser.add_argument(
        "--field",
        choices=["parabolic", "rastrigin", "image"],
        default=None,
        help="default: parabolic (or the world file's)",
    )
    run_parser.add_argument("--light-map", default=None, help="grey-scale image for --field image")
    run_parser.add_argument(
        "--robots", type=int, default=None, help="default 30 (or the world file's)"
    )
    run_parser.add_argument(
        "--duration",
        type=float,
        default=None,
        help="seconds (default 60, or the kilombo file's simulationTime)",
    )
    run_parser.add_argument("--seed", type=int, default=None)
    run_parser.add_argument(
        "--preset",
        choices=["thesis", "kilobot", "kilombo"],
        default=None,
        help="thesis or kilobot (our rules) or kilombo (Kilombo's rules; a --kilombo file's default)",
    )
    run_parser.add_argument("--distance-noise", type=float, default=None, help="mm")
    run_parser.add_argument("--msg-success", type=float, default=None, help="0..1")
    run_parser.add_argument("--transmitters", choices=["all", "uid0"], default="all")
    run_parser.add_argument(
        "--classify",
        choices=["tick", "step"],
        default="tick",
        help="measurement classes every tick (the published code) or once per step",
    )
    run_parser.add_argument("--world", default=None, help="world configuration (TOML)")
    run_parser.add_argument("--kilombo", default=None, help="import a kilombo.json as the world")
    run_parser.add_argument(
        "--sample-every", type=int, default=4, help="ticks between trajectory samples"
    )
    run_parser.set_defaults(handler=run)


def base_world(world: str | None, kilombo: str | None, preset: str | None):
    """The world of a --world TOML or --kilombo file (or the default), under --preset if
    given; returns it and the file's duration (None if it has none). A kilombo.json runs
    under Kilombo's rules unless --preset names one of ours."""
    from sim_backend.world.config import WorldConfig, load_world_config
    from sim_backend.world.kilombo import load_kilombo
    from sim_backend.world.rules import PRESETS, apply_preset

    if world and kilombo:
        from station.errors import StationError

        raise StationError("--world and --kilombo both given: choose one")
    duration = None
    if world:
        config = load_world_config(world)
    elif kilombo:
        rules = PRESETS[preset][0] if preset is not None else "kilombo"
        imported = load_kilombo(kilombo, rules=rules)
        config, duration = imported.world, imported.duration_s
    else:
        config = WorldConfig()
    if preset is not None:
        config = apply_preset(config, preset)
    return config, duration


def build_world_config(args: argparse.Namespace):
    """The world configuration: a TOML or kilombo.json file, then the command-line overrides."""
    from sim_backend.world.config import WorldConfig

    config, file_duration = base_world(args.world, args.kilombo, args.preset)
    duration = args.duration if args.duration is not None else (file_duration or DEFAULT_DURATION_S)
    data = config.model_dump()
    if args.robots is not None:
        data["robots"] = args.robots
    if args.seed is not None:
        data["seed"] = args.seed
    if args.field is not None:
        data["light"]["field"] = args.field
    if args.light_map is not None:
        data["light"]["image_path"] = args.light_map
    if args.distance_noise is not None:
        data["comms"]["distance_noise_mm"] = args.distance_noise
    if args.msg_success is not None:
        data["comms"]["msg_success"] = args.msg_success
    return WorldConfig.model_validate(data), duration


def field_background(world, mm_per_px: float):
    """The light field rendered over the arena as an 8-bit image (row 0 at the top)."""
    import numpy as np

    width, height = world.config.arena.width_mm, world.config.arena.height_mm
    cols, rows = int(np.ceil(width / mm_per_px)), int(np.ceil(height / mm_per_px))
    xs = (np.arange(cols) + 0.5) * mm_per_px - width / 2
    ys = height / 2 - (np.arange(rows) + 0.5) * mm_per_px
    values = world.field.values(*np.meshgrid(xs, ys))
    span = max(float(values.max() - values.min()), 1e-9)
    return np.rint(255 * (values - values.min()) / span).astype(np.uint8)


def run(args: argparse.Namespace) -> int:
    """Run one trial, writing its trajectory and recording (kept up to an interruption)."""
    from pathlib import Path

    import pandas as pd
    from tqdm import tqdm

    from sim_backend.controllers.pvm import STATE_NAMES, PVMConfig, PVMController
    from sim_backend.world.config import TICKS_PER_SECOND
    from sim_backend.world.trajectory import iter_samples, sample_ticks, trajectory_rows
    from sim_backend.world.world import World
    from station.recording import TrialLogger, open_recording, trial_blueprint

    if args.sample_every < 1:
        from station.errors import StationError

        raise StationError(f"--sample-every must be at least 1 tick, got {args.sample_every}")
    config, duration = build_world_config(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    world = World(config, runs=1)
    controller = PVMController(
        PVMConfig(algorithm=args.algorithm, transmitters=args.transmitters, classify=args.classify)
    )
    world.attach(controller)
    total = int(round(duration * TICKS_PER_SECOND))
    rows = []
    interrupted = False
    recording_id = f"sim-{args.algorithm}-seed{config.seed}"
    with open_recording(
        out / "trial.rrd", recording_id=recording_id, blueprint=trial_blueprint("/sim")
    ) as stream:
        logger = TrialLogger(stream, STATE_NAMES, root="/sim")
        logger.log_field(
            field_background(world, FIELD_IMAGE_MM_PER_PX),
            config.arena.width_mm,
            config.arena.height_mm,
            FIELD_IMAGE_MM_PER_PX,
        )
        with tqdm(
            total=len(sample_ticks(total, args.sample_every)),
            unit="samples",
            desc="sim run",
            file=sys.stderr,
            disable=None,
        ) as bar:
            try:
                for state in iter_samples(world, total, args.sample_every):
                    rows.append(trajectory_rows(state, world.uid))
                    read = state.light[0][state.light[0] >= 0]
                    logger.log_sample(
                        state.tick,
                        state.t_s,
                        world.uid[0],
                        state.x_mm[0],
                        state.y_mm[0],
                        state.state[0],
                        float(read.min()) if read.size else None,
                    )
                    bar.update(1)
            except KeyboardInterrupt:
                interrupted = True
    trajectory = pd.concat(rows, ignore_index=True)
    trajectory.to_parquet(out / "trajectory.parquet", index=False)
    succeeded = int(controller.success()[0].sum())
    print(
        f"sim run: {args.algorithm}, {config.robots} robots, {trajectory['t_s'].max():.1f} s, {succeeded} declared success; wrote {out / 'trajectory.parquet'} and {out / 'trial.rrd'}"
    )
    if interrupted:
        print(
            f"kilostation sim: interrupted at tick {world.tick}; kept the trajectory so far",
            file=sys.stderr,
        )
        return 130
    return 0

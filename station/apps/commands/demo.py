"""``kilostation demo``: the lab's day on a virtual lab, every step checked.

A virtual lab starts in this process (its OHC on a pty, its camera served as an HTTP MJPEG
stream, robots with hidden truths, one of them weak); the station picks the time scale this
machine carries, places the robots clear of the corner tags, calibrates the arena, the
roster, the motors and one listener's distance table, uploads CS-CPVM with verification,
runs the parabolic-well trial and matches it with the Kilobot preset and then with the
profiles (``station.apps.lab_day``). The particle study of the thesis is ``kilostation
pso-study``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from station.apps.options import MAX_LAB_ROBOTS, integer, positive_seconds, seed, time_scale

DEMO_PROGRAM = "cs-cpvm"
DEMO_ROBOTS = 6  # at 8 (seed 1) robot 1 misses its speed target by 24% after placement
DEMO_DURATION_S = 120.0  # lab seconds of the trial on the parabolic well
DEMO_RUNS = 20
DEMO_SEED = 1
DEMO_SURVEY_S = 120.0  # lab seconds the listener listens
demo_robots = integer(2, MAX_LAB_ROBOTS)
demo_runs = integer(2, what="a number of simulated runs")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``demo`` subcommand."""
    parser = subparsers.add_parser(
        "demo",
        help="run the lab's day on a virtual lab: place, calibrate, upload, trial, match",
        description=(
            f"Starts a virtual lab of {DEMO_ROBOTS} robots (OHC on a pty, camera over HTTP, one "
            "weak robot), picks the time scale this machine tracks every frame at, places the "
            "robots clear of the corner tags, calibrates the arena, the roster, the motors and "
            "one listener's distance table (OUT/lab), uploads CS-CPVM and checks every robot "
            f"is programmed, runs the parabolic-well trial ({DEMO_DURATION_S:g} lab s) and "
            f"matches it with {DEMO_RUNS} simulated runs, with the Kilobot preset (OUT/match.json,"
            " OUT/report.md, OUT/match.rrd, OUT/real, OUT/ensemble) and with the profiles "
            "(OUT/profiles). Prints both headlines; exits 0 when the day went as planned (the "
            "weak robot named), 3 naming the step that failed."
        ),
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("demo-output"),
        help="output folder (its match files and lab folder are replaced)",
    )
    parser.add_argument(
        "--robots", type=demo_robots, default=DEMO_ROBOTS, help=f"robots ({DEMO_ROBOTS})"
    )
    parser.add_argument(
        "--duration",
        type=positive_seconds,
        default=DEMO_DURATION_S,
        help=f"lab seconds of the trial ({DEMO_DURATION_S:g})",
    )
    parser.add_argument(
        "--runs", type=demo_runs, default=DEMO_RUNS, help=f"simulated runs ({DEMO_RUNS})"
    )
    parser.add_argument(
        "--time-scale",
        type=time_scale,
        default=None,
        help="lab seconds per wall second (default: probed, the fastest with every frame tracked)",
    )
    parser.add_argument("--seed", type=seed, default=DEMO_SEED, help=f"seed ({DEMO_SEED})")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """The demo: the lab's day, each step checked, then how to compare again."""
    import shutil
    import time

    from station.apps.lab_day import DayPlan, run_day
    from station.apps.trials import check_match_fits, matched_kept_run, matched_trial
    from station.outputs import prepare_output_dir

    spec = demo_spec(args.out, args.robots, args.duration, args.seed)
    check_match_fits(spec, args.runs, "demo", "--runs, --robots or --duration")
    out = prepare_output_dir(args.out, "--out")
    shutil.rmtree(out / "lab", ignore_errors=True)  # the day calibrates afresh
    started = time.monotonic()
    print(
        f"demo: the lab's day on a virtual lab of {args.robots} robots: place, calibrate, "
        f"upload {DEMO_PROGRAM}, {args.duration:g} lab s on the parabolic well, "
        f"{args.runs} simulated runs with the preset, then with the profiles",
        flush=True,
    )
    plan = DayPlan(
        robots=args.robots,
        duration_s=args.duration,
        runs=args.runs,
        seed=args.seed,
        out=out,
        time_scale=args.time_scale,
        survey_s=DEMO_SURVEY_S,
    )
    spec = write_demo_spec(out, args.robots, args.duration, args.seed)
    status = run_day(plan, spec, matched_trial, matched_kept_run)
    if status == 0:
        print(
            f"demo: done in {time.monotonic() - started:.0f} s. To compare again with other "
            f"simulator settings, edit [sim] in {out / 'trial.toml'} and run: kilostation "
            f"trial match {out / 'trial.toml'} --real-from {out} --profiles {out / 'lab'} "
            f"--out {out / 'again'}"
        )
    return status


SPEC_TEXT = """\
# The demo's trial (kilostation demo): {program} on the parabolic well, as the thesis ran it.
program = "{program}"
upload = false             # the day uploads it and checks every robot before the trial
duration_s = {duration_s!r}
sample_hz = 10
seed = {seed}

[robots]
count = {robots}

[field]
kind = "parabolic"

# What the simulator assumes. Change it and compare again without the swarm:
#   kilostation trial match {spec} --real-from {out} --out {out}/again
[sim]
motion_preset = "kilobot"
light_noise_sd = 0.0       # light units
msg_success = 1.0          # chance a robot hears a neighbour
distance_noise_mm = 0.0
"""


def demo_spec_text(out: Path, robots: int, duration_s: float, seed: int) -> str:
    """The text of the demo's trial spec, ``out/trial.toml``."""
    return SPEC_TEXT.format(
        program=DEMO_PROGRAM, duration_s=float(duration_s), seed=seed, robots=robots,
        spec=out / "trial.toml", out=out,
    )  # fmt: skip


def demo_spec(out: Path, robots: int, duration_s: float, seed: int):
    """The demo's trial spec as it will be written (nothing is written)."""
    import tomllib

    from station.procedures.trials.spec import trial_spec_from_dict

    text = demo_spec_text(out, robots, duration_s, seed)
    return trial_spec_from_dict(tomllib.loads(text), source="demo options")


def write_demo_spec(out: Path, robots: int, duration_s: float, seed: int):
    """The demo's trial spec, written to ``out/trial.toml`` (to match again) and read back."""
    from station.procedures.trials.spec import load_trial_spec

    path = out / "trial.toml"
    path.write_text(demo_spec_text(out, robots, duration_s, seed))
    return load_trial_spec(path)


def matched_lab_trial(config, spec, out: Path, runs: int, what: str = "demo") -> int:
    """A lab of ``config`` in this process, the real run of ``spec`` on it through its pty and
    camera stream (the arena calibrated from its cleared view), the lab closed, then the match
    of ``runs`` simulated runs into ``out``; the exit status."""
    from sim_backend.programs import load_registry
    from sim_backend.virtual_lab.camera import ArenaScene, VirtualCamera
    from sim_backend.virtual_lab.lab import VirtualLab
    from station.apps.trials import matched_trial
    from station.backend import open_swarm, read_swarm
    from station.backend.real import default_upload_config
    from station.backend.sim import cleared_arena_calibration
    from station.procedures.trials.matched import MatchedSettings
    from station.procedures.trials.warmup import warm_kernels

    registry = load_registry()
    warm_kernels(spec, registry)  # before the lab in this process films the trial
    arena = config.world.arena
    camera = VirtualCamera(
        config.camera_model,
        scene=ArenaScene(width_mm=arena.width_mm, height_mm=arena.height_mm),
        imaging=config.imaging,
        seed=config.seed,
    )
    calibration = cleared_arena_calibration(camera)
    upload = default_upload_config(config.time_scale)
    with VirtualLab(config, registry) as lab:
        print(f"{what}: the lab's OHC is on {lab.port}, its camera at {lab.camera_url}", flush=True)
        backend = open_swarm(
            read_swarm("virtual", lab=lab.lab_file(), calibration=calibration),
            registry=registry,
            upload_config=upload,
            notify=lambda text: print(f"{what}: {text}", file=sys.stderr),
        )

        def release() -> None:  # the simulated runs have the machine to themselves
            backend.close()
            lab.close()

        with backend:
            return matched_trial(
                backend, spec, out, registry, MatchedSettings(runs=runs), what, release=release
            )

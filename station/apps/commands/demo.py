"""``kilostation demo``: the main job on the embedded default, a matched trial on a virtual lab.

A virtual lab of 30 robots starts in this process (its OHC on a pty, its camera served as an
HTTP MJPEG stream); the station calibrates the arena from the camera's view of the cleared
arena, uploads CS-CPVM through the pty, runs the thesis's parabolic-well trial on the lab's
robots (RUN, tracking, pause), closes the lab, simulates the same trial 50 times from the
robots' first tracked poses and compares the two (``trial match``'s outputs). The lab's robots
differ robot to robot as real ones do (hidden truths: motors, sensors, one or two weak
robots); the simulator assumes the Kilobot preset. The particle study of the thesis is
``kilostation pso-study``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from station.apps.options import MAX_LAB_ROBOTS, integer, positive_seconds, seed, time_scale

DEMO_PROGRAM = "cs-cpvm"
DEMO_ROBOTS = 30
DEMO_DURATION_S = 500.0  # the thesis's trial on the parabolic well
DEMO_RUNS = 50
DEMO_TIME_SCALE = 10.0  # a 500 s trial in under a minute of wall time on two cores
DEMO_SEED = 1
# At time scales of 10-20 a loaded machine can hold up the virtual OHC's reader, and the pty
# keeps no timing: packets that arrive together while a boot page is being written are lost.
# The real backend's pacing for a time-scaled lab (300 ms) and four passes instead of three
# leave every robot a whole image.
DEMO_UPLOAD_PASSES = 4
demo_robots = integer(2, MAX_LAB_ROBOTS)
demo_runs = integer(2, what="a number of simulated runs")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``demo`` subcommand."""
    parser = subparsers.add_parser(
        "demo",
        help="run the main job: a matched trial of 30 robots on a virtual lab",
        description=(
            "Starts a virtual lab of 30 robots (OHC on a pty, camera over HTTP), uploads "
            "CS-CPVM through the pty, runs the parabolic-well trial on it (500 lab s, "
            f"{DEMO_TIME_SCALE:g}x real time), simulates the same trial 50 times from the "
            "robots' first tracked poses and compares them: OUT/match.json, OUT/report.md "
            "with OUT/figures, OUT/match.rrd (open it with rerun), OUT/real and OUT/ensemble. "
            "Prints the headline (agree or disagree) and why. The options make a smaller demo."
        ),
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("demo-output"),
        help="output folder (its match files are replaced)",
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
        default=DEMO_TIME_SCALE,
        help=f"lab seconds per wall second ({DEMO_TIME_SCALE:g})",
    )
    parser.add_argument("--seed", type=seed, default=DEMO_SEED, help=f"seed ({DEMO_SEED})")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """The demo: a lab, a real run on it, the ensemble, the comparison, the summary."""
    import time

    from station.apps.trials import check_match_fits
    from station.outputs import prepare_output_dir

    spec = demo_spec(args.out, args.robots, args.duration, args.seed)
    check_match_fits(spec, args.runs, "demo", "--runs, --robots or --duration")
    out = prepare_output_dir(args.out, "--out")
    started = time.monotonic()
    print(
        f"demo: a virtual lab of {args.robots} robots at {args.time_scale:g}x real time; "
        f"{DEMO_PROGRAM} on the parabolic well for {args.duration:g} lab s, then "
        f"{args.runs} simulated runs of the same trial",
        flush=True,
    )
    status = matched_lab_trial(
        lab_config(args.robots, args.time_scale, args.seed),
        write_demo_spec(out, args.robots, args.duration, args.seed),
        out,
        args.runs,
        what="demo",
    )
    if status == 0:
        print(
            f"demo: done in {time.monotonic() - started:.0f} s. To compare again with other "
            f"simulator settings, edit [sim] in {out / 'trial.toml'} and run: kilostation "
            f"trial match {out / 'trial.toml'} --real-from {out} --out {out / 'again'}"
        )
    return status


SPEC_TEXT = """\
# The demo's trial (kilostation demo): {program} on the parabolic well, as the thesis ran it.
program = "{program}"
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


def lab_config(robots: int, scale: float, seed: int, **options):
    """The demo's lab: physical robots (hidden truths) on the parabolic well, placed at random."""
    from sim_backend.virtual_lab.lab import LiveLabConfig

    return LiveLabConfig(robots=robots, time_scale=scale, seed=seed, **options)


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
    upload = default_upload_config(config.time_scale).model_copy(
        update={"passes": DEMO_UPLOAD_PASSES}
    )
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

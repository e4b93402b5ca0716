"""``kilostation virtual-lab``: serve a live virtual lab (OHC pty, robots, camera) until Ctrl-C."""

from __future__ import annotations

import argparse
import signal
import time
from pathlib import Path
from typing import Any

from station.apps.options import (
    DEFAULT_SEED,
    MAX_CAMERA_FPS,
    MAX_LAB_ROBOTS,
    MAX_TIME_SCALE,
    add_programs_option,
    camera_fps,
    integer,
    positive_mm,
    positive_seconds,
    probability,
    seconds,
    seed,
    time_scale,
)

# Lab fields -> the option that sets them (for errors that name what the user typed).
LAB_OPTIONS = {
    "robots": "--robots",
    "ir_loss": "--ir-loss",
    "seed": "--seed",
    "wake_interval_s": "--wake-interval",
    "page_busy_s": "--page-busy",
    "ir_repeat_s": "--ir-repeat",
    "time_scale": "--time-scale",
    "camera_fps": "--camera-fps",
    "programs": "--programs",
    "poses": "--placement",
}


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``virtual-lab`` subcommand."""
    parser = subparsers.add_parser(
        "virtual-lab",
        help="serve a live virtual lab: an OHC on a pseudo-terminal, robots in a world, a camera",
        description=(
            "Open a pseudo-terminal that speaks the OHC's serial protocol to virtual Kilobots "
            "living in a simulated arena, print its path (open it with any serial program, "
            "e.g. `kilostation ohc ... --port PATH`) and the camera stream's URL, then print "
            "the robots' states, programs, upload progress and the camera's rate about once "
            "a second until Ctrl-C. Uploaded images of registered programs run their "
            "controllers; other images run nothing. With --emulate every robot runs the exact "
            "bytes uploaded to it on an emulated ATmega328P (simavr), any image."
        ),
    )
    parser.add_argument(
        "--robots",
        type=integer(1, MAX_LAB_ROBOTS),
        default=30,
        help=f"number of robots, 1..{MAX_LAB_ROBOTS} (default 30)",
    )
    parser.add_argument(
        "--ir-loss",
        type=probability,
        default=0.05,
        help="chance that a robot misses an IR message from the OHC, 0..1 (default 0.05)",
    )
    parser.add_argument(
        "--seed", type=seed, default=DEFAULT_SEED, help=f"random seed (default {DEFAULT_SEED})"
    )
    parser.add_argument(
        "--wake-interval",
        type=positive_seconds,
        default=8.0,
        help="sleeping robots wake every S s (8)",
    )
    parser.add_argument(
        "--page-busy", type=seconds, default=0.117, help="OHC time per boot page, s (0.117)"
    )
    parser.add_argument(
        "--ir-repeat",
        type=positive_seconds,
        default=0.01,
        help="period of repeated messages, s (0.01)",
    )
    parser.add_argument(
        "--time-scale",
        type=time_scale,
        default=1.0,
        help=f"lab seconds per wall second, up to {MAX_TIME_SCALE:g} (default 1: real time); "
        "tell the station the same",
    )
    parser.add_argument(
        "--camera-fps",
        type=camera_fps,
        default=10.0,
        help=f"camera frames per lab second, up to {MAX_CAMERA_FPS:g} (10)",
    )
    parser.add_argument("--no-camera", action="store_true", help="run without the camera")
    parser.add_argument(
        "--placement",
        choices=("grid", "line", "circle", "clear-corners", "poses"),
        default=None,
        metavar="LAYOUT",
        help="start the robots exactly in a layout of `kilostation place` (grid, line, circle: "
        "--spacing-mm apart, heading 0; clear-corners: at random, none on a corner tag; poses: "
        "--poses FILE), for rehearsal (default: at random)",
    )
    parser.add_argument(
        "--spacing-mm", type=positive_mm, default=None, help="--placement grid, line, circle (100)"
    )
    parser.add_argument("--poses", type=Path, default=None, help="--placement poses: the file")
    add_programs_option(
        parser, "a program file or folder of them (TOML) to add to the registry; repeatable"
    )
    parser.add_argument(
        "--describe",
        type=Path,
        metavar="LAB_JSON",
        help="write the lab file (port, camera URL, time scale, arena, roster) once the lab is "
        "up (its folder is made if missing; the file is replaced)",
    )
    parser.add_argument(
        "--listener",
        type=integer(0, 0xFFFF),
        default=None,
        metavar="UID",
        help="wire robot UID's debug serial port to a pty and print its path; the lab file "
        "records both (listener), for ohc debug and calibrate distance",
    )
    parser.add_argument(
        "--emulate",
        action="store_true",
        help="run every robot's flash on an emulated ATmega328P (simavr): any uploaded image "
        "runs, known or not; emulated robots neither send nor hear IR messages yet",
    )
    parser.add_argument(
        "--refresh",
        type=positive_seconds,
        default=1.0,
        help="wall seconds between status lines (1.0)",
    )
    parser.set_defaults(handler=run)


def format_status(status: dict[str, Any], camera_fps: float | None = None) -> str:
    """One line: robots by state, programs, upload progress, the camera, what the OHC does.

    ``camera_fps`` is the rate the camera achieved lately (frames per lab second), if known.
    """
    states = " ".join(f"{name} {count}" for name, count in status["states"].items())
    programs = " ".join(f"{name} {count}" for name, count in status["programs"].items())
    parts = [states, f"programs: {programs}"]
    if status["unknown_images"]:
        parts.append(f"{len(status['unknown_images'])} robots hold an unknown image (idle)")
    upload = status["upload"]
    if upload["in_bootloader"] or upload["completed"]:
        total = upload["page_total"]
        parts.append(
            f"upload: {upload['pages_written']}/{upload['pages_needed']} pages written, "
            f"{upload['completed']} done, {upload['in_bootloader']} in bootloader"
            + (f", {total} pages announced" if total is not None else "")
        )
    camera = status["camera"]
    if camera["fps"]:
        rate = f"{camera_fps:.1f}" if camera_fps is not None else "-"
        parts.append(
            f"camera: {rate}/{camera['fps']:g} fps, {camera['frames_dropped']} frames dropped"
        )
    emulation = status.get("emulation")
    if emulation is not None:
        parts.append(
            f"emulation: {emulation['lab_s_per_wall_s']:.2f} emulated s per wall s, "
            f"{emulation['running']}/{emulation['robots']} robots running, "
            f"{emulation['robot_s_per_wall_s']:.1f} robot-s per wall s"
        )
    ohc = status["ohc"]
    doing = f"repeating {ohc['broadcast']}" if ohc["broadcast"] else "quiet"
    packets = sum(ohc["packets"].values())
    line = f"ohc: {doing}, {packets} packets, {ohc['bytes_lost']} bytes lost"
    if ohc["bytes_garbled"]:
        line += (
            f", {ohc['bytes_garbled']} bytes unreadable at {ohc['wrong_baud']} baud"
            " (the OHC runs at 38400)"
        )
    parts.append(line)
    return " | ".join(parts)


class _RateMeter:
    """Frames rendered per lab second between two status readings."""

    def __init__(self) -> None:
        self._last: tuple[float, int] | None = None

    def update(self, status: dict[str, Any]) -> float | None:
        now, rendered = status["lab_time_s"], status["camera"]["frames_rendered"]
        last, self._last = self._last, (now, rendered)
        if last is None or now <= last[0]:
            return None
        return (rendered - last[1]) / (now - last[0])


def _placement(args: argparse.Namespace) -> tuple[tuple[float, float, float], ...]:
    """The robots' starting poses in the layout ``--placement`` names (uids 1..robots)."""
    import math

    import numpy as np

    from sim_backend.world.config import BODY_DIAMETER_MM, ArenaConfig, FormationConfig
    from sim_backend.world.formation import initial_poses
    from station.errors import StationError
    from station.procedures.placement import (
        Arena,
        clear_corner_targets,
        layout_targets,
        load_poses,
    )

    layout, arena = args.placement, Arena()
    if layout is None:
        raise StationError("--spacing-mm and --poses go with --placement")
    if (args.poses is not None) != (layout == "poses"):
        raise StationError("--placement poses and --poses FILE go together")
    if args.spacing_mm is not None and layout not in ("grid", "line", "circle"):
        raise StationError("--spacing-mm is for --placement grid, line or circle")
    if layout == "poses":
        targets = load_poses(args.poses, arena)
        if sorted(targets.uids) != list(range(1, args.robots + 1)):
            raise StationError(
                f"--poses {args.poses}: give every robot's pose, uids 1..{args.robots}"
            )
        order = np.argsort(targets.uids)
        xy, theta = targets.xy[order], np.nan_to_num(targets.theta_rad[order])
    elif layout == "clear-corners":
        rng = np.random.default_rng(args.seed)
        start = initial_poses(rng, args.robots, ArenaConfig(), FormationConfig(), BODY_DIAMETER_MM)
        xy, theta = clear_corner_targets(start[:, :2], arena), start[:, 2]
    else:
        targets = layout_targets(layout, args.robots, arena, args.spacing_mm or 100.0)
        xy, theta = targets.xy, np.zeros(args.robots)
    return tuple(
        (float(x), float(y), float(t) % (2 * math.pi)) for (x, y), t in zip(xy, theta, strict=True)
    )


def run(args: argparse.Namespace) -> int:
    """Serve until Ctrl-C (or SIGTERM), then print a last status and exit 0."""
    from ohc_protocol.clock import WALL_CLOCK
    from sim_backend.programs import load_registry
    from sim_backend.virtual_lab.lab import LiveLabConfig, VirtualLab
    from station.apps.interrupts import StopRequest
    from station.apps.options import build_model
    from station.outputs import prepare_output_file

    values = {
        "robots": args.robots,
        "ir_loss": args.ir_loss,
        "seed": args.seed,
        "wake_interval_s": args.wake_interval,
        "page_busy_s": args.page_busy,
        "ir_repeat_s": args.ir_repeat,
        "time_scale": args.time_scale,
        "camera": not args.no_camera,
        "camera_fps": args.camera_fps,
        "programs": tuple(str(path) for path in args.programs),
        "emulate": args.emulate,
    }
    if args.placement is not None or args.poses is not None or args.spacing_mm is not None:
        values["poses"] = _placement(args)
    config = build_model(LiveLabConfig, values, options=LAB_OPTIONS)
    registry = load_registry(config.programs)  # the user's program files, before any work
    if args.describe is not None:
        prepare_output_file(args.describe, "--describe")
    lab = VirtualLab(config, registry)
    # Ctrl-C or `kill` (SIGTERM) ends the loop at its next status line; a second one at once.
    try:
        with StopRequest(
            "stopping the virtual lab", signals=(signal.SIGINT, signal.SIGTERM)
        ) as stop:
            emulated = " (emulated ATmega328P)" if args.emulate else ""
            print(f"virtual OHC with {args.robots} robots{emulated} on {lab.port}", flush=True)
            print(f"camera: {lab.camera_url or 'off'}; time scale {lab.clock.scale:g}", flush=True)
            if args.listener is not None:  # before the lab file, which records its port
                port = lab.wire_listener(args.listener)
                print(f"debug serial of robot {args.listener} on {port}", flush=True)
            if args.describe is not None:
                print(f"wrote lab file {lab.write_description(args.describe)}", flush=True)
            print("press Ctrl-C to stop", flush=True)
            meter = _RateMeter()
            while not stop.requested:
                status = lab.status()
                line = format_status(status, meter.update(status))
                print(time.strftime("%H:%M:%S ") + line, flush=True)
                WALL_CLOCK.wait(args.refresh, stop)
        print("stopped; last status: " + format_status(lab.status()), flush=True)
        return 0
    finally:
        lab.close()

"""``kilostation calibrate roster | motors | distance | show``: calibrating the swarm itself.

Each procedure runs on a backend (``--backend sim | virtual | real``, opened by the station's
one opener with the same swarm options as ``trial run``) and keeps what it
measured in a lab folder (the LAB argument), so an interrupted procedure resumes when run
again with the same folder; a first Ctrl-C stops it at the next step, pauses the robots and
stops the broadcast (exit 130). ``sim`` rehearses on the virtual lab's physical robots in
process (``--robots``, ``--seed``); ``virtual`` drives a virtual lab through its pty and
camera stream (``--lab`` its lab file, or one started for the purpose); ``real`` drives an
OHC and a camera (``--port``, ``--camera``, ``--calibration``, or ``--lab``).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

from ohc_protocol.calib import UID_BITS
from station.apps import options
from station.errors import StationError

EXIT_UNCALIBRATED = 3  # the procedure ran, but some robot is left uncalibrated


def add_procedure_options(
    parser: argparse.ArgumentParser, *, roster_help: str | None = None
) -> None:
    """The options every swarm procedure takes: the lab folder, where the swarm is (the
    station's --backend and swarm options) and the rehearsal swarm the station makes."""
    parser.add_argument(
        "lab_folder", metavar="LAB", help="the lab's calibration folder (made if missing)"
    )
    options.add_backend_option(parser, "where the swarm is")
    options.add_swarm_options(
        parser,
        "lab seconds per wall second (sim: paced; a virtual lab started here)",
        roster_help=roster_help,
    )
    parser.add_argument(
        "--robots",
        type=options.integer(1, options.MAX_LAB_ROBOTS),
        default=10,
        help="sim, or a virtual lab started here (10)",
    )
    parser.add_argument(
        "--seed",
        type=options.seed,
        default=options.DEFAULT_SEED,
        help=f"sim, or a virtual lab started here ({options.DEFAULT_SEED})",
    )
    parser.add_argument(
        "--spacing-mm",
        type=options.positive_mm,
        default=200.0,
        help="sim, or a virtual lab started here: robots on a grid this far apart",
    )


ROSTER_HELP = "roster TOML (default: LAB/roster.toml)"


def register(group: argparse._SubParsersAction) -> None:
    """Add ``roster``, ``motors``, ``distance`` and ``show`` to the ``calibrate`` procedures
    (``station.apps.cli`` gives this module that group)."""
    for add in (register_roster, register_motors, register_distance, register_show):
        add(group)


def register_roster(group: argparse._SubParsersAction) -> None:
    """Add ``calibrate roster``."""
    parser = group.add_parser(
        "roster",
        help="read every robot's uid with READUID and the camera; write LAB/roster.toml",
        description=(
            "Track the robots by their tags alone, drive them straight briefly (each tag's "
            "heading offset), then ask READUID bit by bit: robots whose bit is 1 turn left, "
            "and the camera reads every robot's uid at once. Writes LAB/roster.toml with "
            "every robot read completely and reports duplicate uids, robots never seen, "
            "robots that never moved and unreadable bits. Run again with the same LAB, it "
            "reads again only the tags that failed."
        ),
    )
    add_procedure_options(parser)
    parser.add_argument(
        "--tags",
        default=None,
        help="the robots' tag ids, e.g. 1-30,40 (default: the lab file's roster, or 1..robots)",
    )
    parser.add_argument(
        "--bits", type=options.integer(1, UID_BITS), default=16, help="uid bits to read (16)"
    )
    parser.add_argument(
        "--bit-s", type=options.positive_seconds, default=2.5, help="lab seconds per bit (2.5)"
    )
    parser.add_argument(
        "--straight-value",
        type=options.integer(1, 255),
        default=70,
        help="both motors in the drive (70)",
    )
    parser.add_argument("--force", action="store_true", help="allow values above 90")
    parser.set_defaults(handler=run_roster)


def run_roster(args: argparse.Namespace) -> int:
    """Read the roster and print what was read."""
    from station.procedures.calibration.roster import RosterOptions, read_roster
    from vision_tracker.roster import Roster

    tags = None if args.tags is None else parse_tags(args.tags)
    swarm = _read_inputs(args, roster=None if tags is None else Roster.from_tags(tags))
    if tags is None:
        tags = _tags(args, swarm)
        swarm = replace(swarm, roster=Roster.from_tags(tags))
    settings = RosterOptions(
        bits=args.bits,
        bit_s=args.bit_s,
        straight_value=args.straight_value,
        force=args.force,
        arena_mm=_arena_mm(swarm),
    )
    backend = _open(args, swarm)
    with progress_session(args, settings.plan_s(), "roster") as session, backend:
        result = guarded(lambda: read_roster(backend, tags, session, settings), backend)
    if result is None:
        return _interrupted()
    print(f"{'tag':>5} {'uid':>6} {'offset_deg':>10}  {'bits (0 first)':<16}  result")
    written = set(result.roster.tags.tolist())
    for reading in result.readings:
        bits = "".join("?" if b < 0 else str(b) for b in reading.bits)
        uid = "-" if reading.uid is None else str(reading.uid)
        offset = "-" if reading.heading_offset_deg is None else f"{reading.heading_offset_deg:.1f}"
        why = reading.problem or ("" if reading.tag in written else "a duplicate uid")
        outcome = f"FAILED: {why}" if reading.tag not in written else "read"
        print(f"{reading.tag:>5} {uid:>6} {offset:>10}  {bits:<16}  {outcome}")
    print(
        f"roster: {len(result.roster)} of {len(result.readings)} robots written to "
        f"{result.roster_path} in {result.lab_s:.0f} lab s; {len(result.problems)} problems",
        file=sys.stderr,
    )
    return EXIT_UNCALIBRATED if len(result.roster) < len(result.readings) else 0


def register_motors(group: argparse._SubParsersAction) -> None:
    """Add ``calibrate motors``."""
    parser = group.add_parser(
        "motors",
        help="measure every robot's motors with the camera, write per-robot values, verify",
        description=(
            "Sweep the stock CALIB modes (every robot with the same values) and measure each "
            "robot's pivot rates, speed and drift with the camera; fit per-robot curves; "
            "upload the station's calibration program and refine each robot's values near "
            "the targets (addressed writes, motion checks), then RESET and verify. Writes "
            "LAB/profiles/<uid>.json and prints every robot's error against the targets."
        ),
    )
    add_procedure_options(parser, roster_help=ROSTER_HELP)
    parser.add_argument(
        "--turn-deg-s", type=options.positive_float, default=45.0, help="pivot rate target (45)"
    )
    parser.add_argument(
        "--speed-mm-s", type=options.positive_float, default=10.0, help="speed target (10)"
    )
    parser.add_argument(
        "--rounds", type=options.integer(1, 10), default=3, help="refining rounds (3)"
    )
    parser.add_argument("--force", action="store_true", help="allow motor values above 90")
    parser.add_argument(
        "--stock",
        action="store_true",
        help="refine and save each robot with the stock CALIB modes, one robot at a time "
        "(the station says which robot to place alone under the OHC)",
    )
    options.add_programs_option(parser, "program files to add")
    parser.set_defaults(handler=run_motors)


def run_motors(args: argparse.Namespace) -> int:
    """Calibrate the motors and print each robot's values and errors."""
    import numpy as np

    from calibration.profiles import Provenance, now_iso
    from sim_backend.programs import load_registry
    from station.procedures.calibration.motor_plan import CALIBRATED_TEXT
    from station.procedures.calibration.motors import MotorOptions, calibrate_motors

    registry = load_registry(args.programs)
    program = registry.get("calibration").program
    swarm = _read_inputs(args, roster=_roster_path(args))
    roster = swarm.roster
    arena = _arena_mm(swarm)
    settings = MotorOptions(
        turn_deg_s=args.turn_deg_s,
        speed_mm_s=args.speed_mm_s,
        rounds=args.rounds,
        force=args.force,
        arena_mm=arena,
    )
    backend = _open(args, swarm)
    provenance = Provenance(
        measured_at=now_iso(),
        camera=str(getattr(backend, "camera", "the simulator's virtual camera")),
        arena_calibration=str(args.calibration or "made from the camera's first frame"),
        backend=args.backend,
    )
    plan = settings.plan_s(len(roster))
    place = _placer(args, backend) if args.stock else None
    with progress_session(args, plan, "motors") as session, backend:
        result = guarded(
            lambda: calibrate_motors(backend, program, session, settings, provenance, place),
            backend,
        )
    if result is None:
        return _interrupted()
    print(
        f"{'uid':>6} {'tl':>4} {'tr':>4} {'sl':>4} {'sr':>4} {'left%':>7} {'right%':>7} "
        f"{'speed%':>7} {'°/10cm':>7}  result"
    )
    e = result.errors
    for row, uid in enumerate(result.uids):
        values = " ".join("   -" if np.isnan(v) else f"{int(v):>4}" for v in result.values[row])
        errors = " ".join(
            "      -" if np.isnan(e[k][row]) else f"{e[k][row]:>+7.1f}"
            for k in ("left_pct", "right_pct", "speed_pct", "drift_deg_10cm")
        )
        why = result.outcomes.get(int(uid))
        print(f"{uid:>6} {values} {errors}  {'calibrated' if why is None else 'FAILED: ' + why}")
    for uid in result.before:
        print(f"{uid:>6} {'calibrated before (kept)':>62}")
    failed = result.failed
    print(
        f"motors: {len(result.uids) - len(failed) + len(result.before)} of "
        f"{len(result.uids) + len(result.before)} robots calibrated ({CALIBRATED_TEXT}) "
        f"in {result.lab_s:.0f} lab s; profiles in {Path(args.lab_folder) / 'profiles'}"
        + (f"; run again with this LAB to redo the {len(failed)} that failed" if failed else ""),
        file=sys.stderr,
    )
    return EXIT_UNCALIBRATED if failed else 0


def register_distance(group: argparse._SubParsersAction) -> None:
    """Add ``calibrate distance``."""
    parser = group.add_parser(
        "distance",
        help="a survey heard by a wired listener: fit and write its IR tables, its message model",
        description=(
            "Run the station's survey program (robots broadcast and move in place); the "
            "listener, wired through its debug serial port, prints what it hears with the raw "
            "readings, and the camera gives the true distances. Fits the listener's 14-entry "
            "low- and high-gain tables (refusing flat, rising or sparse data), writes them with "
            "the calibration program, and fits its message model (reception and the estimate's "
            "bias and spread against distance) into LAB/profiles/<uid>.json. Run it once per "
            "listener (wire each in turn); a listener surveyed before is fitted again from the "
            "lab folder. Before the survey it checks that the camera tracks enough frames (else "
            "it names the time scale that works), that the listener's neighbours spread over "
            "33 to 100 mm (else it names them), and that every robot runs the survey program "
            "(uploading again to those that do not); it ends with a table of every robot and "
            "exits 3 when one did not run the survey program."
        ),
    )
    add_procedure_options(parser, roster_help=ROSTER_HELP)
    parser.add_argument(
        "--listener",
        type=options.integer(0, 0xFFFE),
        default=None,
        metavar="UID",
        help="the wired robot (default: the listener the --lab file records)",
    )
    parser.add_argument(
        "--debug-port",
        default=None,
        help="the listener's debug serial port (default: the one the --lab file records; a "
        "virtual lab started here wires it itself)",
    )
    parser.add_argument(
        "--survey-s",
        type=options.positive_seconds,
        default=300.0,
        help="lab seconds of survey (300)",
    )
    parser.add_argument("--no-write", action="store_true", help="fit, but do not write the tables")
    options.add_programs_option(parser, "program files to add")
    parser.set_defaults(handler=run_distance, spacing_mm=50.0)  # a survey needs robots in range


def run_distance(args: argparse.Namespace) -> int:
    """Survey with one listener and print its tables and message model."""
    from calibration.profiles import Provenance, now_iso
    from sim_backend.programs import load_registry
    from station.procedures.calibration.distance import DistanceOptions, calibrate_distance

    registry = load_registry(args.programs)
    programs = {
        "survey_program": registry.get("survey").program,
        "calibration_program": registry.get("calibration").program,
    }
    swarm = _read_inputs(args, roster=_roster_path(args))
    args.listener, recorded = _listener(args, swarm.lab)
    settings = DistanceOptions(survey_s=args.survey_s, write=not args.no_write)
    backend = _open(args, swarm)
    with progress_session(args, settings.plan_s(), "distance") as session, backend:
        port = args.debug_port or recorded or _wire(backend, args.listener)
        provenance = Provenance(
            measured_at=now_iso(),
            camera=str(getattr(backend, "camera", "the simulator's virtual camera")),
            arena_calibration=str(args.calibration or "made from the camera's first frame"),
            backend=args.backend,
        )
        result = guarded(
            lambda: calibrate_distance(
                backend, args.listener, port, session, options=settings,
                provenance=provenance, **programs,
            ),
            backend,
        )  # fmt: skip
    if result is None:
        return _interrupted()
    print(f"{'entry_mm':>8} {'low':>5} {'high':>5} {'readings':>8}")
    for k, (low, high, n) in enumerate(
        zip(result.tables.low, result.tables.high, result.tables.support, strict=True)
    ):
        print(f"{33 + 5 * k:>8} {low:>5} {high:>5} {n:>8}")
    model = result.model
    print(f"{'bin_mm':>8} {'p_heard':>7} {'bias_mm':>7} {'sd_mm':>6} {'sent':>6}")
    for row in zip(
        model.distance_mm,
        model.reception,
        model.bias_mm,
        model.spread_mm,
        model.samples,
        strict=True,
    ):
        cells = (
            [f"{row[0]:>8.0f}"]
            + [f"{'-':>7}" if v is None else f"{v:>7.3f}" for v in row[1:4]]
            + [f"{row[4]:>6}"]
        )
        print(" ".join(cells))
    written = "written to its EEPROM" if result.written else "not written (--no-write)"
    failed = _distance_table(args.listener, result, backend.uids, written)
    print(
        f"distance: robot {args.listener} heard {result.survey.sender.size} messages; tables "
        f"{written}; estimates {result.rms_error_mm:.2f} mm RMS off the camera at 33..100 mm"
        + (f"; {len(failed)} robots did not run the survey program" if failed else ""),
        file=sys.stderr,
    )
    return EXIT_UNCALIBRATED if failed else 0


def _distance_table(listener: int, result, uids, written: str) -> list[int]:
    """Print every robot's part in the survey: the listener's tables, what it heard from
    each sender, the robots that did not run the survey program (returned)."""
    import numpy as np

    survey = result.survey
    print(f"{'uid':>6} {'role':<8} {'heard':>6}  result")
    for uid in sorted(int(u) for u in uids):
        heard = int(np.count_nonzero(survey.sender == uid))
        if uid == listener:
            print(
                f"{uid:>6} {'listener':<8} {survey.sender.size:>6}  calibrated (tables {written})"
            )
        elif uid in survey.not_running:
            print(f"{uid:>6} {'sender':<8} {heard:>6}  FAILED: {survey.not_running[uid]}")
        else:
            print(f"{uid:>6} {'sender':<8} {heard:>6}  " + ("heard" if heard else "not heard"))
    return sorted(survey.not_running)


def _listener(args: argparse.Namespace, lab) -> tuple[int, str | None]:
    """The listener's uid (--listener, or the lab file's) and the debug port the lab file
    records for it (None: not recorded); a listener the lab did not wire is refused."""
    wired = None if lab is None else lab.listener
    if args.listener is None:
        if wired is None:
            raise StationError(
                "--listener UID is needed (no lab file records a listener: virtual-lab "
                "--listener UID records one)"
            )
        return wired.uid, wired.debug_port
    if wired is None or wired.uid == args.listener:
        return args.listener, None if wired is None else wired.debug_port
    if args.debug_port is None:
        raise StationError(
            f"--listener {args.listener}: the lab file's listener is robot {wired.uid} (on "
            f"{wired.debug_port}); give --debug-port for robot {args.listener}"
        )
    return args.listener, None


def _wire(backend, uid: int) -> str:
    """The listener's debug port where the station can wire it itself (a lab in process)."""
    if hasattr(backend, "wire_listener"):
        return backend.wire_listener(uid)
    lab = getattr(backend, "lab", None)
    if lab is not None:
        return lab.wire_listener(uid)
    raise StationError("--debug-port is needed: where is the listener's debug serial port?")


def _placer(args: argparse.Namespace, backend):
    """How robots are placed under the OHC one at a time: the simulator's reach, or the user."""
    if args.backend == "sim":
        return lambda uid: backend.reach(None if uid is None else [uid])
    if args.backend == "virtual":
        raise StationError(
            "--stock needs robots placed by hand under the OHC; a virtual lab's OHC reaches "
            "every robot (calibrate without --stock: the calibration program addresses each)"
        )

    def ask(uid: int | None) -> None:
        if uid is None:
            text = "put every robot back in the OHC's range, then press Enter: "
        else:
            text = f"place robot {uid} alone under the OHC (the others out of range), then press Enter: "
        input(text)

    return ask


def register_show(group: argparse._SubParsersAction) -> None:
    """Add ``calibrate show``."""
    parser = group.add_parser(
        "show",
        help="print a lab's robot profiles as a table",
        description="Print every robot profile of a lab folder (LAB/profiles/<uid>.json).",
    )
    parser.add_argument("lab_folder", metavar="LAB", help="the lab's calibration folder")
    parser.set_defaults(handler=run_show)


def run_show(args: argparse.Namespace) -> int:
    """Print the profiles."""
    from calibration.profiles import load_profiles, profiles_table

    print(profiles_table(load_profiles(args.lab_folder).values()))
    return 0


# ----- shared by the procedures ------------------------------------------------------------
def _arena_mm(swarm) -> tuple[float, float] | None:
    """The arena's size, where the station knows it (a lab file; a swarm it makes)."""
    if swarm.lab is not None:
        arena = swarm.lab.arena
        return (arena.width_mm, arena.height_mm)
    if swarm.makes_swarm:
        from sim_backend.world.config import ArenaConfig

        arena = ArenaConfig()
        return (arena.width_mm, arena.height_mm)
    return None


def parse_tags(text: str) -> list[int]:
    """Tag ids from "1-30,40"; a bad list is a StationError naming --tags."""
    tags: list[int] = []
    for part in text.split(","):
        first, dash, last = part.strip().partition("-")
        if not first.isdigit() or (dash and not last.isdigit()):
            raise StationError(f"--tags: {part.strip()!r} is not a tag id or a range like 1-30")
        low, high = int(first), int(last) if dash else int(first)
        if high < low:
            raise StationError(f"--tags: the range {part.strip()!r} runs backwards")
        tags.extend(range(low, high + 1))
    if len(set(tags)) != len(tags):
        raise StationError("--tags: a tag id is listed twice")
    return tags


def _tags(args: argparse.Namespace, swarm) -> list[int]:
    """The robots' tags when --tags names none: the lab file's, or those of the swarm the
    station makes (1..robots; the opener asked for --tags where neither is known)."""
    if swarm.lab is not None:
        return [line.tag for line in swarm.lab.roster]
    return list(range(1, args.robots + 1))


def _roster_path(args: argparse.Namespace) -> Path:
    """``--roster``, or the lab folder's roster (which must exist)."""
    path = args.roster or Path(args.lab_folder) / "roster.toml"
    if args.roster is None and not path.is_file():
        raise StationError(f"{path}: no roster (run calibrate roster first, or give --roster)")
    return path


def _read_inputs(args: argparse.Namespace, *, roster):
    """What the user named to reach the swarm (with ``roster``), checked and read, then the
    lab folder made: each fault one error naming its option or file, before any work."""
    from station.backend import read_swarm
    from station.outputs import prepare_output_dir

    named = {**options.swarm_options(args), "roster": roster}
    swarm = read_swarm(args.backend, **named, roster_option="--tags")
    prepare_output_dir(args.lab_folder, "LAB")
    return swarm


def _open(args: argparse.Namespace, swarm) -> Any:
    """The backend ``swarm`` names; a swarm the station makes is ``--robots`` robots (uids
    1..robots carrying tags = uids) on a grid ``--spacing-mm`` apart, seeded ``--seed``:
    the virtual lab's physical robots in process (sim) or a virtual lab (virtual)."""
    from sim_backend.world.config import WorldConfig
    from station.backend import SimWorld, open_swarm

    grid = {"kind": "grid", "spacing_mm": args.spacing_mm}
    uids = list(range(1, args.robots + 1))
    world = SimWorld(
        world=WorldConfig(robots=args.robots, seed=args.seed, formation=grid),
        uids=uids,
        physical=True,
        tracked=True,
        tags=uids,
        camera_fps=4.0,
    )
    lab = {"robots": args.robots, "seed": args.seed, "world": {"formation": grid}}
    return open_swarm(swarm, world=world, lab_options=lab)


def progress_session(args: argparse.Namespace, plan_s: float, what: str):
    """The calibration Session of ``calibrate WHAT`` on the lab folder (progress, Ctrl-C)."""
    from station.apps.progress import calibration_session

    return calibration_session(Path(args.lab_folder), plan_s, f"calibrate {what}")


def guarded(work, backend):
    """Run ``work()``; an interruption pauses the robots and gives None (what was measured
    stays in the lab folder)."""
    from calibration.errors import Interrupted

    try:
        return work()
    except Interrupted:
        backend.safe_stop("interrupted")
        return None


def _interrupted() -> int:
    from station.apps.progress import interrupted

    return interrupted("calibrate", "run it again with the same LAB to resume")

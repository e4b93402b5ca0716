"""``kilostation ohc``: drive a Kilobot overhead controller (OHC) over its serial port.

Every subcommand takes ``--port`` (a device, a pty or any pyserial URL; default: the one FTDI
OHC attached). Commands the OHC repeats are followed by STOP after ``--duration`` seconds
unless ``--keep`` is given; Ctrl-C also ends them with STOP.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ohc_protocol.upload import DEFAULT_IR_LOSS
from station.apps.options import integer, milliseconds, number, positive_seconds, seconds

# Commands that the OHC repeats: CLI name -> (message type name, default duration in s, help).
# Sleeping robots wake every 8 s to listen, so WAKEUP runs longer than that by default.
BROADCASTS: dict[str, tuple[str, float, str]] = {
    "bootload": ("BOOT", 3.0, "send BOOT: robots enter their bootloader, ready for upload"),
    "run": ("RUN", 3.0, "send RUN: robots start (or resume) their program"),
    "pause": ("WAKEUP", 3.0, "pause running robots (kilogui's Pause sends WAKEUP): they go IDLE"),
    "wakeup": ("WAKEUP", 10.0, "wake sleeping robots (they listen every 8 s): they go IDLE"),
    "sleep": ("SLEEP", 3.0, "put robots to sleep (low power, waking every 8 s to listen)"),
    "voltage": ("VOLTAGE", 3.0, "robots show their battery level on the LED"),
    "reset": ("RESET", 3.0, "restart the robots' program (setup() runs again)"),
    "charge": ("CHARGE", 3.0, "robots enter charging mode"),
}
CALIB_DEFAULT_S = 3.0
SEND_DEFAULT_S = 3.0
FIRMWARE_HINT = (
    "kilolib's OHC firmware never replies: is this an OHC with the pre-2013 firmware "
    "(single ASCII letters at 19200 baud, not supported) or another device?"
)


# -- argument types (argparse turns their errors into one-line usage errors) -----------------
motor_value = integer(0, 255, base=0, what="a motor value")
robot_uid = integer(0, 0xFFFF, base=0, what="a robot uid")
user_type = integer(0, 127, base=0, what="a user message type")  # 128..255: system commands
passes_count = integer(1, 100_000, what="a number of passes")
loss_share = number(0.0, 0.9)  # --ir-loss: the share of IR parts lost
EXIT_UNPROGRAMMED = 3  # ohc upload: a tracked robot was left unprogrammed
# Upload fields -> the option that sets them (for errors that name what the user typed).
UPLOAD_OPTIONS = {
    "packet_gap_s": "--gap-ms",
    "passes": "--passes",
    "duration_s": "--time",
    "bootload_s": "--bootload-s",
}


def hex_bytes(text: str) -> bytes:
    """Up to 9 message data bytes written in hex, e.g. ``01ff`` or ``"01 ff"``."""
    try:
        data = bytes.fromhex(text.replace(":", " "))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not hex bytes (e.g. 01ff)") from None
    if len(data) > 9:
        raise argparse.ArgumentTypeError(f"a message carries at most 9 data bytes, got {len(data)}")
    return data


# -- parser ------------------------------------------------------------------------------
def _add_port(parser: argparse.ArgumentParser, *, required: bool = False, lab: bool = True) -> None:
    """--port, and (for the OHC's commands, not a robot's debug port) --lab."""
    parser.add_argument(
        "--port",
        required=required,
        help="serial device, pty or pyserial URL (default: the one FTDI 0403:6001 OHC attached)",
    )
    if not lab:
        return
    parser.add_argument(
        "--lab",
        type=Path,
        default=None,
        help="lab file (from virtual-lab --describe): its OHC port (and, to upload, its camera)",
    )


def _add_duration(parser: argparse.ArgumentParser, default_s: float) -> None:
    parser.add_argument(
        "--duration",
        type=seconds,
        default=default_s,
        metavar="S",
        help=f"seconds the OHC repeats the message before STOP (default {default_s:g})",
    )
    parser.add_argument(
        "--keep",
        action="store_true",
        help="leave the OHC repeating after --duration (end it later with `ohc stop`)",
    )


def register(subparsers) -> None:
    """Add ``ohc`` and its subcommands."""
    parser = subparsers.add_parser(
        "ohc",
        help="drive the overhead controller: upload, run, pause, sleep, calibrate, ...",
        description=(
            "Talk to a Kilobot overhead controller (OHC) at 38400 8N1 over serial. The OHC "
            "never replies; if robots do not react, check the port and the OHC's firmware."
        ),
    )
    commands = parser.add_subparsers(
        dest="ohc_command", metavar="SUBCOMMAND", required=True, parser_class=type(parser)
    )

    ports = commands.add_parser("ports", help="list serial ports, marking FTDI OHCs")
    ports.set_defaults(handler=run_ports)

    for name, (message_type, default_s, help_text) in BROADCASTS.items():
        sub = commands.add_parser(name, help=help_text, description=help_text)
        _add_port(sub)
        _add_duration(sub, default_s)
        sub.set_defaults(handler=run_broadcast, message_type=message_type)

    stop = commands.add_parser("stop", help="send STOP: the OHC ends any repeating broadcast")
    _add_port(stop)
    stop.set_defaults(handler=run_stop)

    led = commands.add_parser("led", help="toggle the OHC's own LED (a link check you can see)")
    _add_port(led)
    led.set_defaults(handler=run_led)

    send = commands.add_parser(
        "send",
        help="broadcast a user message (up to 9 data bytes in hex)",
        description="Broadcast a user message: HEXBYTES (up to 9, zero-padded) and --type.",
    )
    _add_port(send)
    send.add_argument("data", metavar="HEXBYTES", type=hex_bytes, help="data bytes, e.g. 01ff")
    send.add_argument("--type", type=user_type, default=0, help="message type 0..127 (default 0)")
    send.add_argument("--single", action="store_true", help="send the message once, not repeated")
    _add_duration(send, SEND_DEFAULT_S)
    send.set_defaults(handler=run_send)

    _register_calib(commands)
    _register_upload(commands)

    debug = commands.add_parser(
        "debug",
        help="print a robot's debug serial output with timestamps",
        description=(
            "Read text lines from a robot's debug serial port (38400 8N1): --port, or the "
            "listener's port a lab file records."
        ),
    )
    _add_port(debug, lab=False)
    debug.add_argument(
        "--lab",
        type=Path,
        default=None,
        help="lab file (from virtual-lab --describe --listener UID): its listener's debug port",
    )
    debug.add_argument("--time", type=positive_seconds, metavar="S", help="stop after S seconds")
    debug.set_defaults(handler=run_debug)


def _register_calib(commands) -> None:
    calib = commands.add_parser(
        "calib",
        help="motor calibration: uid, left, right, straight, save",
        description=(
            "Broadcast a calibration value to every robot in range. left/right/straight make "
            "robots move with the value; save (after a test) writes the values to EEPROM."
        ),
    )
    modes = calib.add_subparsers(
        dest="calib_mode", metavar="MODE", required=True, parser_class=type(calib)
    )
    uid = modes.add_parser("uid", help="set the robots' uid")
    uid.add_argument("uid", type=robot_uid, help="uid 0..65535")
    for name, what in (("left", "turn left"), ("right", "turn right")):
        sub = modes.add_parser(name, help=f"{what} with the motor at VALUE")
        sub.add_argument("value", type=motor_value, help="motor value 0..255 (usually 60..75)")
    straight = modes.add_parser("straight", help="go straight with the motors at LEFT RIGHT")
    straight.add_argument("left", type=motor_value, help="left motor value 0..255")
    straight.add_argument("right", type=motor_value, help="right motor value 0..255")
    modes.add_parser("save", help="write the tested values and uid to EEPROM")
    for sub in modes.choices.values():
        _add_port(sub)
        _add_duration(sub, CALIB_DEFAULT_S)
        sub.add_argument(
            "--force", action="store_true", help="allow motor values above 90 (kilolib warns)"
        )
        sub.set_defaults(handler=run_calib)


def _register_upload(commands) -> None:
    upload = commands.add_parser(
        "upload",
        help="upload a program (an Intel-HEX file or a registered program's name)",
        description=(
            "Send BOOT, then passes of the size packet and every page, paced for the OHC, "
            "then STOP. Robots that missed part of a page get it on a later pass. With --lab "
            "the lab's camera watches the robots: passes go on until every tracked robot has "
            "left its bootloader (at most --max-passes), and each robot is reported programmed "
            "or not (exit status 3 when one is not). Without a camera the passes are those the "
            "--ir-loss needs for 99%% of robots, unverified. --camera (with --port and --roster) "
            "watches through a camera given explicitly, as --lab does."
        ),
    )
    _add_port(upload)
    upload.add_argument(
        "file",
        metavar="FILE|NAME",
        help="Intel-HEX program (at most 28,160 bytes), or a registered program's name",
    )
    upload.add_argument(
        "--passes",
        type=passes_count,
        help="exactly this many passes (default: until verified, or what --ir-loss needs)",
    )
    upload.add_argument(
        "--max-passes",
        type=passes_count,
        metavar="N",
        help="with a camera, pass at most N times (default: what the part loss measured from "
        "the robots' page flashes in the first pass needs for every robot)",
    )
    upload.add_argument(
        "--ir-loss",
        type=loss_share,
        default=DEFAULT_IR_LOSS,
        metavar="P",
        help=f"chance an IR part is lost, 0..0.9 (default {DEFAULT_IR_LOSS:g}): without a "
        "camera the passes are what it needs; with one, the prior of the loss measured",
    )
    upload.add_argument(
        "--time",
        type=positive_seconds,
        metavar="S",
        help="send pages for at most S seconds after BOOT (at least one pass must fit)",
    )
    upload.add_argument(
        "--gap-ms",
        type=milliseconds,
        default=None,
        metavar="MS",
        help="least time between packets (default 130, 300 on a time-scaled lab; the OHC "
        "loses pages below ~117)",
    )
    upload.add_argument(
        "--bootload-s",
        type=seconds,
        default=3.0,
        metavar="S",
        help="seconds of BOOT first (default 3)",
    )
    upload.add_argument(
        "--camera",
        default=None,
        help="watch the robots with this camera (device index or URL) through --port's OHC: "
        "verified as with --lab (needs --roster; --calibration, else the arena is calibrated "
        "from the first frame)",
    )
    upload.add_argument(
        "--roster",
        type=Path,
        default=None,
        help="with --camera: the roster file (which tag is on which robot)",
    )
    upload.add_argument(
        "--calibration",
        type=Path,
        default=None,
        help="with --camera: the arena calibration file (from calibrate arena)",
    )
    upload.add_argument(
        "--no-bootload",
        action="store_true",
        help="skip BOOT: continue an upload to robots already in their bootloader",
    )
    upload.set_defaults(handler=run_upload)


# -- handlers ----------------------------------------------------------------------------
def _port(args) -> str | None:
    """The port asked for: --port, or the one --lab's lab file names."""
    if getattr(args, "lab", None) is None:
        return args.port
    from ohc_protocol.errors import OHCError

    if args.port is not None:
        raise OHCError("give --port or --lab, not both (the lab file names its port)")
    from sim_backend.virtual_lab.labfile import load_lab_file

    return load_lab_file(args.lab).port


def _open(args):
    from ohc_protocol.link import OHCLink

    return OHCLink(_port(args))


def _warn_if_replied(link) -> None:
    """Bytes coming back mean the device is not kilolib's OHC firmware; say so."""
    if link.port.startswith("loop://"):
        return
    count = link.unexpected_input()
    if count:
        print(
            f"kilostation ohc: warning: received {count} bytes from {link.port}; {FIRMWARE_HINT}",
            file=sys.stderr,
        )


def _broadcast(args, message, label: str) -> int:
    """Repeat ``message`` for ``args.duration`` s, then STOP (unless --keep); report it.

    Ctrl-C ends the broadcast early with STOP (exit 130); a second one stops at once, and the
    link still sends STOP on the way out.
    """
    from station.apps.interrupts import StopRequest
    from station.apps.progress import interrupted

    with StopRequest(f"ending {label} with STOP") as stop, _open(args) as link:
        if not link.broadcast(message, args.duration, keep=args.keep, cancel=stop):
            return interrupted("ohc", f"sent STOP after {label}")
        _warn_if_replied(link)
        if args.keep:
            print(f"{label} left repeating on {link.port}; end it with `kilostation ohc stop`")
        else:
            print(f"sent {label} on {link.port} for {args.duration:g} s, then STOP")
    return 0


def run_broadcast(args) -> int:
    from ohc_protocol.messages import Message, MessageType

    message = Message.command(MessageType[args.message_type])
    return _broadcast(args, message, args.message_type)


def run_send(args) -> int:
    from ohc_protocol.messages import user_message

    message = user_message(args.data, args.type)
    label = f"message type {args.type} data {message.data.hex()}"
    if not args.single:
        return _broadcast(args, message, label)
    with _open(args) as link:
        link.send_once(message)
        _warn_if_replied(link)
        print(f"sent {label} once on {link.port}")
    return 0


def run_stop(args) -> int:
    from ohc_protocol.packets import Stop

    with _open(args) as link:
        link.send(Stop(), paced=False)
        print(f"sent STOP on {link.port}")
    return 0


def run_led(args) -> int:
    from ohc_protocol.packets import LedToggle

    with _open(args) as link:
        link.send(LedToggle(), paced=False)
        _warn_if_replied(link)
        print(f"toggled the OHC LED on {link.port}")
    return 0


def run_calib(args) -> int:
    from ohc_protocol import calib
    from ohc_protocol.errors import PacketError

    mode = args.calib_mode
    if mode == "uid":
        payload = calib.calib_uid(args.uid)
    elif mode == "left":
        payload = calib.calib_turn_left(args.value)
    elif mode == "right":
        payload = calib.calib_turn_right(args.value)
    elif mode == "straight":
        payload = calib.calib_straight(args.left, args.right)
    else:
        payload = calib.calib_save()
    values = [getattr(args, name) for name in ("value", "left", "right") if hasattr(args, name)]
    too_fast = [v for v in values if v > calib.MOTOR_SAFE_MAX]
    if too_fast and not args.force:
        raise PacketError(
            f"motor value {too_fast[0]} is above {calib.MOTOR_SAFE_MAX}: kilolib warns that "
            "high values held for long damage the motors; pass --force to send it anyway"
        )
    return _broadcast(args, payload.to_message(), f"CALIB {payload.mode.name}")


def run_ports(args) -> int:
    from ohc_protocol.ports import describe_port, is_ohc, serial_ports

    ports = serial_ports()
    if not ports:
        print("no serial ports found")
    for port in ports:
        mark = "  <- OHC (FTDI 0403:6001)" if is_ohc(port) else ""
        print(f"{describe_port(port)}{mark}")
    return 0


def run_upload(args) -> int:
    from ohc_protocol.upload import UploadConfig, check_time_fits, passes_needed
    from station.apps.options import build_model

    program = _program(args.file)
    values = dict(
        packet_gap_s=args.gap_ms if args.gap_ms is not None else _default_gap_s(args),
        passes=args.passes,
        duration_s=args.time,
        bootload_s=0.0 if args.no_bootload else args.bootload_s,
    )
    given = {key: value for key, value in values.items() if value is not None}
    config = build_model(UploadConfig, given, options=UPLOAD_OPTIONS)
    check_time_fits(program, config, time_name="--time", gap_name="--gap-ms")
    if config.below_hardware_pacing:
        print(
            f"kilostation ohc upload: warning: {config.packet_gap_s * 1000:g} ms between packets is "
            "below the 130 ms a real OHC needs; pages will be lost",
            file=sys.stderr,
        )
    if args.lab is not None or args.camera is not None:
        return _upload_watched(args, program, config)
    for option, value in (("--roster", args.roster), ("--calibration", args.calibration)):
        if value is not None:
            from ohc_protocol.errors import OHCError

            raise OHCError(f"{option} is for watching the upload: give --camera too")
    if args.passes is None and args.time is None:
        needed = passes_needed(program.page_count, args.ir_loss)
        config = config.model_copy(update={"passes": args.max_passes or needed})
    report = _upload_raw(args, program, config)
    print(
        f"{program.name}: {program.page_count} pages (sha256 {program.sha256[:12]}), "
        f"{report.passes_completed} complete passes, {report.packets_sent} packets in "
        f"{report.elapsed_s:.1f} s; STOP sent"
    )
    if report.ended_by == "cancel":
        from station.apps.progress import interrupted

        return interrupted("ohc upload", "sent STOP")
    print(
        f"could not verify (no camera: give --lab, or --camera with --roster, to watch the robots); {config.passes} passes "
        f"program 99% of robots at {args.ir_loss:g} part loss. Robots still blinking blue "
        f"missed a page: run `kilostation ohc upload --no-bootload {args.file}` for more passes"
    )
    return 0


def _default_gap_s(args) -> float:
    """The packet gap when --gap-ms is not given: the hardware's, or a time-scaled lab's."""
    from station.backend.real import default_upload_config

    scale = 1.0
    if args.lab is not None:
        from sim_backend.virtual_lab.labfile import load_lab_file

        scale = load_lab_file(args.lab).time_scale
    return default_upload_config(scale).packet_gap_s


def _program(file: str):
    """The program FILE names: an Intel-HEX file, or else a registered program's name."""
    from ohc_protocol.program import load_hex

    path = Path(file)
    if path.exists() or path.suffix.lower() in (".hex", ".ihx"):
        return load_hex(path)
    from sim_backend.programs import load_registry

    return load_registry().get(file).program


def _upload_bar(program, config, total):
    """The progress bar of an upload and the function that advances it by steps."""
    from ohc_protocol.packets import PAGE_SIZE
    from station.apps.progress import long_work

    per_pass = program.page_count + 1
    boot_steps = 1 if config.bootload_s > 0 else 0
    # First Ctrl-C: cancel between packets (the upload ends with STOP and its report);
    # a second one stops at once, and the link still sends STOP on the way out.
    work = long_work(
        f"BOOT {config.bootload_s:g} s" if boot_steps else "upload",
        total=total,
        unit="step",
        stopping="ending the upload with STOP",
        shown=True,
    )

    def advance(bar, count: int) -> None:
        bar.update(count)
        packets = bar.n - boot_steps
        if packets <= 0:
            bar.set_description("upload", refresh=False)
            return
        rate = bar.format_dict.get("rate") or 0.0
        current = (packets - 1) // per_pass + 1
        of = f"/{config.passes}" if config.passes else ""
        page_bytes_s = rate * PAGE_SIZE * program.page_count / per_pass
        bar.set_postfix_str(f"pass {current}{of}, {page_bytes_s:.0f} B/s", refresh=False)

    return work, advance


def _upload_raw(args, program, config):
    """Upload over the OHC alone (no camera): exactly the configured passes or time."""
    from ohc_protocol.upload import upload, upload_steps

    work_context, advance = _upload_bar(program, config, upload_steps(program, config))
    with _open(args) as link, work_context as work:
        return upload(
            link,
            program,
            config,
            progress=lambda count: advance(work.bar, count),
            cancel=work.stop,
        )


def _upload_watched(args, program, config) -> int:
    """Upload through the lab's OHC with its camera watching; report every robot."""
    from station.apps.progress import interrupted
    from station.backend.opening import open_swarm, read_swarm

    if args.lab is not None:
        from ohc_protocol.errors import OHCError

        for option, value in (("--port", args.port), ("--camera", args.camera)):
            if value is not None:
                raise OHCError(f"give {option} or --lab, not both (the lab file names it)")
        request = read_swarm("virtual", lab=args.lab)
    else:
        request = read_swarm(
            "real",
            port=args.port,
            camera=args.camera,
            roster=args.roster,
            calibration=args.calibration,
        )
    with open_swarm(request, upload_config=config, ir_loss=args.ir_loss) as swarm:
        limits = dict(passes=args.passes, duration_s=args.time)
        total = swarm.upload_steps(program, **limits)
        work_context, advance = _upload_bar(program, config, total)
        with work_context as work:
            result = swarm.upload(
                program,
                **limits,
                max_passes=args.max_passes,
                progress=lambda count: advance(work.bar, count),
                cancel=work.stop,
            )
    print(
        f"{program.name}: {program.page_count} pages (sha256 {program.sha256[:12]}), "
        f"{result.passes_completed} complete passes in {result.elapsed_s:.1f} s; STOP sent"
    )
    if result.ended_by == "cancel":
        return interrupted("ohc upload", "sent STOP")
    if result.measured_ir_loss is not None:
        print(
            f"part loss measured from {result.loss_pages} page flashes: "
            f"{result.measured_ir_loss:.1%} (--ir-loss {args.ir_loss:g} as the prior); "
            f"at most {result.max_passes} passes"
        )
    words = {True: "programmed", False: "NOT programmed", None: "not verified"}
    for uid, ok in sorted(result.programmed.items()):
        why = result.why.get(uid)
        print(f"robot {uid}: {words[ok]}" + (f" ({why})" if why else ""))
    missing = result.unprogrammed
    if missing:
        print(
            f"kilostation ohc upload: {len(missing)} robots not programmed: "
            f"{', '.join(map(str, missing))}",
            file=sys.stderr,
        )
        return EXIT_UNPROGRAMMED
    return 0


def _debug_port(args) -> str:
    """The debug port asked for: --port, or the listener's port --lab's lab file records."""
    from ohc_protocol.errors import OHCError

    if args.lab is None:
        if args.port is None:
            raise OHCError("give --port (the robot's debug serial port) or --lab")
        return args.port
    if args.port is not None:
        raise OHCError("give --port or --lab, not both (the lab file names the debug port)")
    from sim_backend.virtual_lab.labfile import load_lab_file

    listener = load_lab_file(args.lab).listener
    if listener is None:
        raise OHCError(
            f"--lab {args.lab}: the lab file records no listener's debug port (start the lab "
            "with virtual-lab --listener UID, or give --port)"
        )
    return listener.debug_port


def run_debug(args) -> int:
    from ohc_protocol.debug_serial import DebugSerialReader

    with DebugSerialReader(_debug_port(args)) as reader:
        for line in reader.lines(duration_s=args.time):
            print(f"{line.t_s:10.3f}  {line.text}", flush=True)
    return 0

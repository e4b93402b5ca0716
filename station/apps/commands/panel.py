"""``kilostation panel``: the control panel in a browser, over any backend.

Serves the page on 127.0.0.1 and prints its URL; ``--host`` serves it to other machines,
behind a token the URL carries (over HTTPS with ``--certfile``). Ctrl-C (or the last tab closed for ``--grace`` seconds)
makes the safe stop: robots paused, the broadcast stopped.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from dataclasses import replace
from pathlib import Path

from station.apps.options import (
    DEFAULT_SEED,
    MAX_TIME_SCALE,
    add_backend_option,
    add_detector_option,
    add_programs_option,
    add_swarm_options,
    integer,
    positive_seconds,
    seed,
)

DEFAULT_HTTP_PORT = 8765
DEFAULT_OUT = "panel-trials"
panel_robots = integer(1, 500, what="a number of robots")  # tagged below the corner tags' ids
http_port = integer(0, 65535, what="a TCP port")


def register(subparsers) -> None:
    """Add the ``panel`` subcommand."""
    parser = subparsers.add_parser(
        "panel",
        help="the control panel in a browser: kilogui's buttons, the live tracked arena, trials",
        description=(
            "Serve the control panel on 127.0.0.1 (print its URL): serial port, bootload, "
            "upload, run, pause, sleep, wakeup, voltage, reset, charge, stop, the OHC's LED, "
            "user messages, the calibration dialog, the camera with the tracked robots, "
            "trials and a log of every command sent. Backends: --lab LAB (a virtual lab's "
            "file), --backend virtual (a virtual lab started for the panel), --backend real "
            "(--port, --camera, --calibration, --roster, or --lab) or --backend sim."
        ),
    )
    add_backend_option(parser, "the backend (default with --lab: virtual)", required=False)
    add_swarm_options(
        parser, f"lab seconds per wall second (sim, virtual; at most {MAX_TIME_SCALE:g})"
    )
    parser.add_argument(
        "--robots", type=panel_robots, default=10, help="robots (sim, virtual; default 10)"
    )
    parser.add_argument(
        "--seed",
        type=seed,
        default=DEFAULT_SEED,
        help=f"seed (sim, virtual; default {DEFAULT_SEED})",
    )
    add_programs_option(parser)
    parser.add_argument(
        "--spec",
        action="append",
        type=Path,
        default=[],
        metavar="TOML",
        dest="specs",
        help="a trial spec offered in the page (repeatable; a TOML in --out can be typed there too)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path(DEFAULT_OUT),
        help=f"folder of the trials run from the panel (default {DEFAULT_OUT})",
    )
    parser.add_argument(
        "--host",
        default=None,
        help="serve to other machines on this address (e.g. 0.0.0.0), behind a token",
    )
    parser.add_argument(
        "--certfile",
        type=Path,
        default=None,
        metavar="PEM",
        help="serve over HTTPS with this certificate (the token then never crosses in clear)",
    )
    parser.add_argument(
        "--keyfile",
        type=Path,
        default=None,
        metavar="PEM",
        help="the certificate's private key (default: in --certfile)",
    )
    parser.add_argument(
        "--http-port",
        type=http_port,
        default=DEFAULT_HTTP_PORT,
        help=f"TCP port of the page (default {DEFAULT_HTTP_PORT}; 0: any free one)",
    )
    parser.add_argument(
        "--grace",
        type=positive_seconds,
        default=10.0,
        metavar="S",
        help="seconds after the last tab closed before the safe stop (default 10)",
    )
    add_detector_option(parser)
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Open the backend, serve the panel until Ctrl-C, make the safe stop."""
    from sim_backend.programs import load_registry
    from station.apps.interrupts import StopRequest
    from station.apps.options import swarm_options
    from station.apps.panel.server import LOOPBACK, PanelServer, new_token
    from station.apps.panel.session import PanelSession
    from station.apps.panel.view import ViewPump
    from station.backend import read_swarm
    from station.outputs import prepare_output_dir
    from station.procedures.trials.spec import load_trial_spec

    certificate = _certificate(args)
    swarm = read_swarm(_backend_name(args), **swarm_options(args))
    registry = load_registry(args.programs)
    for spec in args.specs:
        load_trial_spec(spec)  # a bad spec is refused now, not when chosen in the page
    out = prepare_output_dir(args.out, "--out")
    connector = _connector(swarm, args, registry)
    session = PanelSession(connector, trials_out=out, specs=tuple(args.specs), echo=_to_stderr)
    server = None
    view = ViewPump(session)
    try:
        session.connect(required=not (swarm.has_port and connector.port is None))
        token = None if args.host is None else new_token()
        server = PanelServer(
            session,
            host=args.host or LOOPBACK,
            port=args.http_port,
            grace_s=args.grace,
            token=token,
            notify=_to_stderr,
            certificate=certificate,
        )
        server.start()
        session.start()
        view.start()
        print(f"kilostation panel: {server.url}", flush=True)
        if token is not None:
            print(f"kilostation panel: token {token} (the URL carries it)", flush=True)
            if certificate is None:
                _to_stderr(
                    "plain HTTP: the token crosses the network in clear (--certfile serves HTTPS)"
                )
        print(
            f"kilostation panel: {connector.description}; Ctrl-C ends the panel "
            "(robots paused, broadcast stopped)",
            file=sys.stderr,
            flush=True,
        )
        with StopRequest(
            "pausing the robots and closing the panel", signals=(signal.SIGINT, signal.SIGTERM)
        ) as stop:
            while not stop():
                time.sleep(0.1)
    finally:
        view.close()
        session.close("Ctrl-C ended the panel")
        if server is not None:
            server.close()
    return 0


def _backend_name(args: argparse.Namespace) -> str:
    """The backend named: --lab alone is the virtual backend on that lab."""
    from station.apps.options import OptionError

    if args.backend is not None:
        return args.backend
    if args.lab is not None:
        return "virtual"
    raise OptionError(
        "choose a backend: --lab LAB, --backend sim, --backend virtual or --backend real"
    )


def _certificate(args: argparse.Namespace):
    """The HTTPS certificate named (None: plain HTTP), checked before anything is opened."""
    from station.apps.options import OptionError
    from station.apps.panel.server import Certificate

    if args.certfile is None:
        if args.keyfile is not None:
            raise OptionError("--keyfile is the key of --certfile: give --certfile too")
        return None
    return Certificate(args.certfile, args.keyfile).check()


def _connector(swarm, args: argparse.Namespace, registry):
    """How the panel opens its backend: ``swarm`` (a virtual backend without a lab file on a
    lab the panel starts and keeps across reconnections) and the world of --robots, --seed."""
    from station.apps.panel.connect import Connector, panel_world

    lab = None
    if swarm.starts_lab:
        lab = _own_lab(args, swarm.time_scale or 1.0, registry)
        swarm = replace(swarm, lab=lab.lab_file(), time_scale=None)
    return Connector(swarm, registry, world=panel_world(args.robots, args.seed), lab=lab)


def _own_lab(args: argparse.Namespace, scale: float, registry):
    """A virtual lab started for the panel (closed with it)."""
    from sim_backend.virtual_lab.lab import LiveLabConfig, VirtualLab

    config = LiveLabConfig(
        robots=args.robots,
        seed=args.seed,
        time_scale=scale,
        programs=tuple(str(path) for path in args.programs),
    )
    return VirtualLab(config, registry=registry)


def _to_stderr(text: str) -> None:
    print(f"kilostation panel: {text}", file=sys.stderr, flush=True)

"""The ``kilostation`` command line: subcommands, one-line user errors, exit status 2.

Each subcommand lives in its own module under ``station/apps/commands`` and exposes
``register(subparsers)``; a module of ``FAMILY_MODULES`` registers more actions of another
module's subcommand (``trial match``), so no command imports another. The module keeps heavy imports inside its handler so that
``kilostation --help`` stays quick. Numeric options take their ``type=`` from
``station.apps.options``, output paths are checked by ``station.outputs`` before any work, and user
files are read through ``ohc_protocol.files``: every mistake is one line and exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from station import __version__
from station.apps.interrupts import EXIT_INTERRUPTED

# Subcommand modules, in the order ``--help`` lists them.
COMMAND_MODULES: tuple[str, ...] = (
    "station.apps.commands.demo",
    "station.apps.commands.pso_study",
    "station.apps.commands.swarm_study",
    "station.apps.commands.sweep",
    "station.apps.commands.sim",
    "station.apps.commands.trial",
    "station.apps.commands.trial_match",
    "station.apps.commands.trial_fit",
    "station.apps.commands.programs",
    "station.apps.commands.ohc",
    "station.apps.commands.virtual_lab",
    "station.apps.commands.panel",
    "station.apps.commands.track",
    "station.apps.commands.calibrate",
    "station.apps.commands.calibrate_swarm",
    "station.apps.commands.place",
)
# Modules that add actions to a subcommand registered before them: module -> that subcommand.
FAMILY_MODULES: dict[str, str] = {
    "station.apps.commands.trial_match": "trial",
    "station.apps.commands.trial_fit": "trial",
    "station.apps.commands.calibrate_swarm": "calibrate",
}

# Root errors a user can cause, one per package; the CLI prints them as a single line.
USER_ERROR_ROOTS = (
    ("station.errors", "StationError"),
    ("station.backend", "BackendError"),
    ("sim_backend.errors", "SimError"),
    ("ohc_protocol.errors", "OHCError"),
    ("vision_tracker.errors", "TrackerError"),
    ("calibration.errors", "CalibrationError"),
)

EXIT_USER_ERROR = 2


class OneLineErrorParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line on stderr and exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_USER_ERROR, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every subcommand registered."""
    parser = OneLineErrorParser(
        prog="kilostation",
        description="Lab control station for Kilobot swarms: studies, simulation, the OHC, tracking.",
    )
    parser.add_argument("--version", action="version", version=f"kilostation {__version__}")
    subparsers = parser.add_subparsers(
        dest="command", metavar="COMMAND", required=True, parser_class=OneLineErrorParser
    )
    for module_name in COMMAND_MODULES:
        family = FAMILY_MODULES.get(module_name)
        target = subparsers if family is None else _actions(subparsers.choices[family])
        importlib.import_module(module_name).register(target)
    _name_commands(parser)
    return parser


def _actions(parser: argparse.ArgumentParser) -> argparse._SubParsersAction:
    """The actions (subparsers) of a subcommand's parser."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action
    raise ValueError(f"{parser.prog} has no actions to add to")


def _name_commands(parser: argparse.ArgumentParser) -> None:
    """Give every (sub)parser a default ``command_prog``: its name in messages (``kilostation sim run``)."""
    parser.set_defaults(command_prog=parser.prog)
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for subparser in action.choices.values():
                _name_commands(subparser)


def user_error_types() -> tuple[type[BaseException], ...]:
    """The exception classes that mean "the user did something wrong", not a bug."""
    import pydantic

    roots: list[type[BaseException]] = [pydantic.ValidationError]
    for module_name, class_name in USER_ERROR_ROOTS:
        roots.append(getattr(importlib.import_module(module_name), class_name))
    return tuple(roots)


def format_user_error(error: BaseException) -> str:
    """One line that says what went wrong and where."""
    import pydantic

    from ohc_protocol.files import describe_problems

    if isinstance(error, pydantic.ValidationError):
        return f"invalid {error.title}: {describe_problems(error)}"
    return str(error)


def main(argv: Sequence[str] | None = None) -> int:
    """Run one subcommand; user errors end in one line on stderr and exit status 2."""
    parser = build_parser()
    args = parser.parse_args(argv)
    name = args.command_prog
    try:
        from station.apps.options import resolve_backend

        resolve_backend(args)  # --lab implies --backend
        return int(args.handler(args) or 0)
    except KeyboardInterrupt:  # a second Ctrl-C (station.apps.interrupts): stopped at once
        print(f"{name}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except user_error_types() as error:
        print(f"{name}: error: {format_user_error(error)}", file=sys.stderr)
        return EXIT_USER_ERROR
    except OSError as error:
        if error.filename is None:
            raise
        print(f"{name}: error: {error.strerror}: {error.filename}", file=sys.stderr)
        return EXIT_USER_ERROR


if __name__ == "__main__":
    sys.exit(main())

"""``kilostation programs``: the registered programs (built-in and users' program files)."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers) -> None:
    """Add the ``programs`` subcommand with ``list`` and ``show``."""
    parser = subparsers.add_parser(
        "programs",
        help="the registered programs: image, simulator controller, description",
        description=(
            "Programs are bundles of an Intel-HEX image (what the robots run) and the "
            "simulator's controller for it. Built-in: the four thesis controllers. Add one "
            "with a program TOML file (name, hex, controller = 'module:Class') passed with "
            "--programs or listed in $KILOSTATION_PROGRAMS."
        ),
    )
    actions = parser.add_subparsers(
        dest="programs_action", metavar="ACTION", required=True, parser_class=type(parser)
    )
    list_parser = actions.add_parser("list", help="one line per program")
    show_parser = actions.add_parser("show", help="everything about one program")
    show_parser.add_argument("name", help="program name")
    for sub in (list_parser, show_parser):
        sub.add_argument(
            "--programs",
            action="append",
            type=Path,
            default=[],
            metavar="PATH",
            help="program file or folder to register (repeatable)",
        )
    list_parser.set_defaults(handler=run_list)
    show_parser.set_defaults(handler=run_show)


def run_list(args: argparse.Namespace) -> int:
    """Print name, pages, image hash, controller and description of every program."""
    from sim_backend.programs import load_registry

    registry = load_registry(args.programs)
    rows = [("NAME", "PAGES", "IMAGE SHA-256", "CONTROLLER", "DESCRIPTION")]
    for bundle in registry:
        program = bundle.program
        rows.append(
            (
                bundle.name,
                str(program.page_count),
                bundle.sha256[:16],
                bundle.controller,
                bundle.description,
            )
        )
    widths = [max(len(row[i]) for row in rows) for i in range(4)]
    for row in rows:
        print(
            "  ".join(cell.ljust(width) for cell, width in zip(row, widths, strict=False))
            + "  "
            + row[4]
        )
    return 0


def run_show(args: argparse.Namespace) -> int:
    """Print every fact of one program, one per line."""
    from sim_backend.programs import load_registry

    bundle = load_registry(args.programs).get(args.name)
    program = bundle.program
    facts = {
        "name": bundle.name,
        "description": bundle.description,
        "source": bundle.source,
        "image": str(bundle.hex_path),
        "pages": program.page_count,
        "bytes": len(program.image),
        "image sha-256": bundle.sha256,
        "controller": bundle.controller,
        "options": ", ".join(f"{k} = {v!r}" for k, v in bundle.options.items()) or "(none)",
    }
    width = max(len(key) for key in facts)
    for key, value in facts.items():
        print(f"{key.ljust(width)}  {value}")
    return 0

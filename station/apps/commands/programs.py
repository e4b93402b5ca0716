"""``kilostation programs``: the registered programs (built-in and users' program files)."""

from __future__ import annotations

import argparse

from station.apps.options import add_programs_option


def register(subparsers) -> None:
    """Add the ``programs`` subcommand with ``list``, ``show`` and ``build``."""
    parser = subparsers.add_parser(
        "programs",
        help="the registered programs: image, simulator controller, description",
        description=(
            "Programs are bundles of an Intel-HEX image (what the robots run) and the "
            "simulator's controller for it. Built-in: the four thesis controllers, the "
            "calibration and survey programs and a minimal example, whose C sources are in "
            "firmware/ (`programs build` builds their images). Add one with a program TOML "
            "file (name, hex, controller = 'module:Class' or c_source = 'file.c') passed with "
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
        add_programs_option(sub)
    list_parser.set_defaults(handler=run_list)
    show_parser.set_defaults(handler=run_show)
    build_parser = actions.add_parser(
        "build",
        help="build the station's programs for the robots and register their images",
        description=(
            "Builds every program in firmware/ for the ATmega328P with avr-gcc against a "
            "kilolib checkout (make -C firmware KILOLIB=...), then registers each image's "
            "SHA-256 with its program, so uploads send the built image and the virtual lab "
            "runs the program's controller for it. The images go to firmware/build (or "
            "$KILOSTATION_FIRMWARE_BUILD), where the registry reads them."
        ),
    )
    build_parser.add_argument(
        "--kilolib", default=None, metavar="PATH", help="kilolib checkout (default: $KILOLIB)"
    )
    build_parser.set_defaults(handler=run_build)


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
        "image kind": bundle.image_kind,
        "controller": bundle.controller,
        "options": ", ".join(f"{k} = {v!r}" for k, v in bundle.options.items()) or "(none)",
        "C source": str(bundle.c_source) if bundle.c_source else "(none)",
        "C controller": bundle.c_controller or "(none)",
    }
    width = max(len(key) for key in facts)
    for key, value in facts.items():
        print(f"{key.ljust(width)}  {value}")
    return 0


def run_build(args: argparse.Namespace) -> int:
    """Build the images, register their hashes and say what was built."""
    import os

    from sim_backend.programs.builds import build_dir, build_images
    from sim_backend.programs.registry import program_sources
    from station.errors import StationError

    kilolib = args.kilolib or os.environ.get("KILOLIB")
    if not kilolib:
        raise StationError(
            "programs build needs a kilolib checkout: --kilolib PATH (or set $KILOLIB); "
            "`make -C firmware check` compile-checks the programs without one"
        )
    built = build_images(kilolib, program_sources())
    for image in built:
        print(f"{image.name:12s} {image.pages:3d} pages  {image.sha256[:16]}  {image.hex_path}")
    print(f"programs build: {len(built)} images registered in {build_dir()}")
    return 0

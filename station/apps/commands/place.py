"""``kilostation place LAYOUT``: drive every robot to its place with the camera in the loop."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from station.apps import options
from station.errors import StationError

EXIT_NOT_PLACED = 3
LAYOUT_HELP = (
    "grid: a square lattice at the arena's centre, --spacing-mm apart; line: a row along x "
    "through the centre, --spacing-mm apart; circle: a ring at the centre, neighbours "
    "--spacing-mm apart along it; clear-corners: only the robots on or near a corner tag move, "
    "just clear of it, the others stay; poses: each robot (by uid) to its pose in --poses FILE "
    "(CSV with the header uid,x_mm,y_mm[,theta_deg], or TOML [[robot]] tables with those keys)"
)


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``place`` subcommand."""
    from station.procedures.placement import LAYOUTS

    parser = subparsers.add_parser(
        "place",
        help="drive the robots to a layout with the camera in the loop (placement program)",
        description=(
            "Upload the station's placement program, find every robot with the camera, assign "
            "robots to the layout's places (least total distance) and drive them there, robot "
            "by robot or a few far apart at once, with addressed moves (turn left, turn right, "
            "straight, for a number of ticks) through the OHC, watching each move: a robot "
            "that does not move on its first move is named. Ends with a table per robot "
            "(placed, or not and why: not tracked, not responding, blocked, not reached), "
            "leaves the swarm paused, and exits 3 when a robot is not placed. Layouts: "
            f"{LAYOUT_HELP}. Every place lies inside the arena, clear of the corner tags, and "
            "no two places are closer than a body (33 mm) plus 10 mm."
        ),
    )
    parser.add_argument("layout", choices=LAYOUTS, metavar="LAYOUT", help="|".join(LAYOUTS))
    options.add_backend_option(parser, "where the swarm is")
    options.add_swarm_options(parser, "lab seconds per wall second (virtual; sim: paced)")
    parser.add_argument(
        "--robots",
        type=options.integer(1, options.MAX_LAB_ROBOTS),
        default=10,
        help="sim, or a virtual lab started here: robots at random places (10)",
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
        default=None,
        help="grid, line, circle: centre to centre (100)",
    )
    parser.add_argument("--poses", type=Path, default=None, help="the poses file (layout poses)")
    parser.add_argument(
        "--tolerance-mm", type=options.positive_mm, default=10.0, help="placed within (10)"
    )
    parser.add_argument(
        "--heading-tolerance-deg",
        type=options.number(0.0, 180.0, low_open=True, unit="degrees"),
        default=10.0,
        help="where the poses file gives theta_deg (10)",
    )
    parser.add_argument(
        "--max-rounds",
        type=options.integer(1, 100),
        default=8,
        help="rounds of turn-and-go per robot (8)",
    )
    options.add_programs_option(parser, "program files to add")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Check the layout, open the swarm, place it and print the table; 3 if not all placed."""
    from sim_backend.programs import load_registry
    from station.backend import read_swarm
    from station.procedures.placement import PlacementOptions, place_robots

    swarm = read_swarm(args.backend, **options.swarm_options(args))
    program = load_registry(args.programs).get("placement").program
    arena = _arena(swarm)
    targets = _targets(args, arena, _robot_count(args, swarm))
    settings = PlacementOptions(
        tolerance_mm=args.tolerance_mm,
        heading_tolerance_deg=args.heading_tolerance_deg,
        max_rounds=args.max_rounds,
    )
    with _open(args, swarm) as backend:
        result = place_robots(backend, program, targets, arena, settings)
    print(result.table())
    placed = sum(robot.placed for robot in result.robots)
    print(
        f"place {args.layout}: {placed} of {len(result.robots)} robots placed in "
        f"{result.rounds} rounds, {result.lab_s:.0f} lab s; the swarm is paused",
        file=sys.stderr,
    )
    return 0 if result.all_placed else EXIT_NOT_PLACED


def _arena(swarm):
    """The arena: the lab file's, else the thesis arena."""
    from station.procedures.placement import Arena

    if swarm.lab is None:
        return Arena()
    arena = swarm.lab.arena
    return Arena(arena.width_mm, arena.height_mm, arena.corner_tags.size_mm)


def _robot_count(args: argparse.Namespace, swarm) -> int:
    """How many robots the swarm has: the roster's, the lab file's, or ``--robots``."""
    if swarm.roster is not None:
        return len(swarm.roster.uids)
    if swarm.lab is not None:
        return len(swarm.lab.roster)
    if args.backend == "real":
        raise StationError("the real backend needs --roster (or --lab)")
    return args.robots


def _targets(args: argparse.Namespace, arena, robots: int):
    """The layout's targets (None: clear the corners), checked before any work."""
    from station.procedures.placement import layout_targets, load_poses

    if args.layout == "poses":
        if args.poses is None:
            raise StationError("place poses: --poses FILE is needed")
        targets = load_poses(args.poses, arena)
        if args.spacing_mm is not None:
            raise StationError("place poses: --spacing-mm is for grid, line and circle")
        return targets
    if args.poses is not None:
        raise StationError(f"place {args.layout}: --poses is for the poses layout")
    if args.layout == "clear-corners":
        if args.spacing_mm is not None:
            raise StationError("place clear-corners: --spacing-mm is for grid, line and circle")
        return None
    return layout_targets(args.layout, robots, arena, args.spacing_mm or 100.0)


def _open(args: argparse.Namespace, swarm) -> Any:
    """The backend ``swarm`` names; a swarm the station makes is ``--robots`` robots (uids
    1..robots carrying tags = uids) at random places, seeded ``--seed``: the virtual lab's
    physical robots in process, filmed and tracked (sim), or a virtual lab (virtual)."""
    from sim_backend.world.config import WorldConfig
    from station.backend import SimWorld, open_swarm

    uids = list(range(1, args.robots + 1))
    world = SimWorld(
        world=WorldConfig(robots=args.robots, seed=args.seed),
        uids=uids,
        physical=True,
        tracked=True,
        tags=uids,
        camera_fps=4.0,
    )
    return open_swarm(swarm, world=world, lab_options={"robots": args.robots, "seed": args.seed})

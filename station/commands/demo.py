"""``kilostation demo``: the main job on the embedded default (until the station demo exists,
the full-size particle study)."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``demo`` subcommand."""
    parser = subparsers.add_parser(
        "demo",
        help="run the main job: the full-size particle study of the thesis",
        description="Runs the thesis's full particle study (every function, noise level and "
        "both algorithms, 100 runs each, arena setting) and says where its outputs are.",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("demo-output"),
        help="output folder (the study goes to OUT/pso-study; its files there are replaced)",
    )
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Run the full particle study into ``--out``/pso-study."""
    from sim_backend.pso.config import StudyConfig
    from station.commands.pso_study import run_study_to

    return run_study_to(StudyConfig(), args.out / "pso-study")

"""Walk the real ``kilostation`` parsers: every command and each of its arguments, and a CLI runner."""

from __future__ import annotations

import argparse
from collections.abc import Iterator

from station.apps.cli import build_parser, main


def leaf_parsers(
    parser: argparse.ArgumentParser | None = None, path: tuple[str, ...] = ()
) -> Iterator[tuple[tuple[str, ...], argparse.ArgumentParser]]:
    """Every command that runs something (``("sim", "run")``, ``("ohc", "calib", "uid")``...)."""
    parser = parser or build_parser()
    groups = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not groups:
        yield path, parser
    for group in groups:
        for name, sub in group.choices.items():
            yield from leaf_parsers(sub, (*path, name))


def arguments(parser: argparse.ArgumentParser) -> Iterator[argparse.Action]:
    """The arguments a user types values for (not --help, flags or subcommand groups)."""
    for action in parser._actions:
        if isinstance(
            action,
            argparse._HelpAction
            | argparse._VersionAction
            | argparse._StoreTrueAction
            | argparse._SubParsersAction,
        ):
            continue
        yield action


def name_of(action: argparse.Action) -> str:
    """How argparse names an argument in its errors: the long option, or the positional's name."""
    if action.option_strings:
        return max(action.option_strings, key=len)
    return action.metavar or action.dest


def run_cli(argv: list[str]) -> int:
    """The exit status of ``kilostation ARGV`` run in-process, whether returned or exited with."""
    try:
        return main(argv)
    except SystemExit as exit_:
        return exit_.code if isinstance(exit_.code, int) else 1

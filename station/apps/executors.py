"""The executor options every study command takes, and the executor they ask for.

``add_executor_options(parser)`` adds ``--executor local|ray``, ``--ray-address ADDR`` and
``--workers N``; ``make_executor(args)`` turns them into a sim_backend executor (not started:
use it in a ``with``). ``local`` runs the chunks in this process, or in N local processes;
``ray`` runs them as Ray tasks on a Ray started for the command (N CPUs, default all) or on
the cluster at ``--ray-address``. Every executor gives the same rows.
"""

from __future__ import annotations

import argparse
import sys

from station.apps.options import positive_int
from station.errors import StationError

EXECUTORS = ("local", "ray")


class ExecutorOptionError(StationError):
    """The executor options do not fit together (the message names them)."""


def add_executor_options(parser: argparse.ArgumentParser) -> None:
    """Add the executor option group to a study command's parser."""
    group = parser.add_argument_group(
        "executor", "where the chunks of runs are computed (every choice gives the same rows)"
    )
    group.add_argument(
        "--executor",
        choices=EXECUTORS,
        default="local",
        help="local: this machine (default); ray: Ray tasks, locally or on a cluster",
    )
    group.add_argument(
        "--ray-address",
        default=None,
        metavar="ADDR",
        help="the Ray cluster to run on (HOST:PORT, ray://HOST:PORT or auto; default: a Ray "
        "started for the command)",
    )
    group.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        help="local: processes to spread the chunks over (default 1: this process); ray: CPUs "
        "of the Ray started for the command (default all)",
    )


def make_executor(args: argparse.Namespace):
    """The executor the options ask for (checked here, started by its ``with``)."""
    from sim_backend.executors.local import LocalExecutor

    workers = args.workers
    if args.executor == "local":
        if args.ray_address is not None:
            raise ExecutorOptionError("--ray-address needs --executor ray")
        return LocalExecutor(workers=workers or 1)
    from sim_backend.executors.ray_cluster import RayExecutor, host_and_port

    if args.ray_address is not None:
        if workers is not None:
            raise ExecutorOptionError(
                "--workers sets the CPUs of a Ray started for the command; a cluster at "
                "--ray-address uses all of its own"
            )
        if args.ray_address not in ("auto", "local"):
            host_and_port(args.ray_address)  # a malformed address fails before any work
    return RayExecutor(address=args.ray_address, num_cpus=workers)


def study_parts(out, config, tables: tuple[str, ...]):
    """The part store of a study under ``out``/parts for ``config`` (a pydantic model): a
    folder made with other settings is refused, naming them."""
    from sim_backend.executors.parts import PARTS_FOLDER, PartStore

    return PartStore.open(
        out / PARTS_FOLDER, config.model_dump(mode="json"), tables, what=f"--out {out}"
    )


def writing_outputs(out):
    """A context for writing a study's outputs under ``out``: a full disk there is one line
    (exit 2) that names the folder and says the finished chunks are kept."""
    from sim_backend.executors.parts import disk_full_is_one_line

    return disk_full_is_one_line(
        out,
        f"--out {out}",
        "the finished chunks are kept: free some space and run the same command again to "
        "write the outputs",
    )


def stopped_at_once(command: str, out, kept: int, total: int, remove_outputs) -> int:
    """After a second Ctrl-C: ``remove_outputs(out)`` (an earlier run's summary would describe
    fewer runs than the parts now hold), say what the parts keep and how to finish; exit 130."""
    from sim_backend.executors.parts import PARTS_FOLDER
    from station.apps.interrupts import EXIT_INTERRUPTED

    remove_outputs(out)
    print(
        f"kilostation {command}: stopped at once: {kept} of {total} runs kept in "
        f"{out / PARTS_FOLDER}, no summary written; the same command again computes the rest "
        "and writes it",
        file=sys.stderr,
    )
    return EXIT_INTERRUPTED

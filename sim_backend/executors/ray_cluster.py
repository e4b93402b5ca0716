"""Tasks as Ray tasks: on a Ray started for the command, or on a cluster at an address.

Every task is submitted at once; Ray runs one per CPU it has, anywhere in the cluster, and
re-runs a task whose worker or node died (``MAX_RETRIES`` times). Tasks report work to a small
actor that the caller polls, so progress sums every worker. A stop request cancels the tasks not
finished (a running one is interrupted at its next Python step). Each task's compiled loops use
as many threads as the CPUs Ray gave it. The cluster's nodes need kilostation installed (the
same version), as tasks name our functions, not ship them.
"""

from __future__ import annotations

import logging
import os
import socket
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from sim_backend.executors.base import (
    Executor,
    ExecutorError,
    ProgressTally,
    ShouldStop,
    TaskFn,
    TaskReporter,
    never,
)

MAX_RETRIES = 3  # re-runs of a task whose worker or node died
POLL_S = 0.2  # how often the caller reads the progress board and the stop request
PROBE_S = 3.0  # how long to wait for a cluster's address to accept a connection
GCS_PORT = 6379  # Ray's default port at a cluster's head
CLIENT_PORT = 10001  # Ray Client's default port (ray://HOST)


def import_ray():
    """The ray module, or one clear error saying how to install it."""
    try:
        import ray
    except ImportError:
        raise ExecutorError(
            "--executor ray needs Ray: pip install 'kilostation[cluster]'"
        ) from None
    return ray


def host_and_port(address: str, option: str = "--ray-address") -> tuple[str, int]:
    """The host and port of a Ray address (``HOST[:PORT]`` or ``ray://HOST[:PORT]``)."""
    client = address.startswith("ray://")
    rest = address.removeprefix("ray://")
    host, sep, port = rest.rpartition(":")
    if not sep:
        host, port = rest, ""
    host = host.strip("[]")
    if not host or (port and not port.isdigit()):
        raise ExecutorError(f"{option} {address}: not a Ray address (HOST:PORT or ray://HOST:PORT)")
    return host, int(port) if port else (CLIENT_PORT if client else GCS_PORT)


def check_reachable(address: str, option: str = "--ray-address") -> None:
    """Refuse at once an address where nothing accepts a connection (Ray itself would retry
    for minutes)."""
    host, port = host_and_port(address, option)
    try:
        socket.create_connection((host, port), timeout=PROBE_S).close()
    except OSError as error:
        reason = error.strerror or type(error).__name__
        raise ExecutorError(
            f"{option} {address}: no Ray cluster answers at {host}:{port} ({reason})"
        ) from None


class RayExecutor(Executor):
    """Tasks on Ray: a local Ray started for the command (``address=None``, ``num_cpus`` CPUs,
    default all) or the cluster at ``address``; a Ray already running in this process is used
    as it is."""

    name = "ray"

    def __init__(
        self, address: str | None = None, num_cpus: int | None = None, option: str = "--ray-address"
    ) -> None:
        self.address = address
        self.num_cpus = num_cpus
        self.option = option
        self._owned = False

    def start(self) -> None:
        ray = import_ray()
        target = self.address or os.environ.get("RAY_ADDRESS")
        if target and target not in ("auto", "local"):
            check_reachable(target, self.option)
        if ray.is_initialized():
            return
        local = {"num_cpus": self.num_cpus} if self.address is None else {}
        try:
            ray.init(
                address=self.address,
                include_dashboard=False,
                log_to_driver=False,
                logging_level=logging.WARNING,
                **local,
            )
        except (ConnectionError, TimeoutError, RuntimeError) as error:
            where = f"{self.option} {target}" if target else "--executor ray"
            raise ExecutorError(f"{where}: cannot start or join Ray: {error}") from None
        self._owned = True

    def close(self) -> None:
        if self._owned:
            import_ray().shutdown()
            self._owned = False

    def run(
        self,
        fn: TaskFn,
        items: Sequence[Any],
        progress: Callable[[int], None] | None = None,
        stop: ShouldStop | None = None,
    ) -> Iterator[tuple[int, Any]]:
        ray = import_ray()
        if not ray.is_initialized():
            raise ExecutorError("RayExecutor.run: start the executor first (use it in a with)")
        stop = stop or never
        tally = ProgressTally(progress)
        board = ray.remote(num_cpus=0)(ProgressBoard).remote()
        task = ray.remote(num_cpus=1, max_retries=MAX_RETRIES)(run_ray_task)
        pending = {task.remote(fn, index, item, board): index for index, item in enumerate(items)}
        try:
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1, timeout=POLL_S)
                for index, done in ray.get(board.take.remote()).items():
                    tally.update(index, done)
                for ref in ready:
                    index = pending.pop(ref)
                    result = _result(ray, ref)
                    if result is not None:
                        yield index, result
                if stop():
                    break
        finally:
            for ref in pending:
                ray.cancel(ref)
            ray.kill(board)


def _result(ray, ref) -> Any:
    """A finished task's result; a task's own error is raised as itself (a user error stays
    one line), with Ray's report of it chained."""
    try:
        return ray.get(ref)
    except ray.exceptions.RayTaskError as error:
        cause = getattr(error, "cause", None)
        if isinstance(cause, Exception):
            raise cause from error
        raise


class ProgressBoard:
    """A Ray actor: the latest cumulative work of each task, taken (and cleared) by the caller."""

    def __init__(self) -> None:
        self._done: dict[int, int] = {}

    def update(self, index: int, done: int) -> None:
        """Task ``index`` has done ``done`` units in all."""
        if done > self._done.get(index, 0):
            self._done[index] = done

    def take(self) -> dict[int, int]:
        """The reports since the last take."""
        taken, self._done = self._done, {}
        return taken


def run_ray_task(fn: TaskFn, index: int, item: Any, board) -> Any:
    """One task on a Ray worker: its compiled loops use the CPUs Ray gave it; reports go to
    the board."""
    import numba
    import ray

    cpus = ray.get_runtime_context().get_assigned_resources().get("CPU", 1.0)
    numba.set_num_threads(max(1, min(int(cpus), numba.config.NUMBA_NUM_THREADS)))
    return fn(item, TaskReporter(index, lambda i, done: board.update.remote(i, done)), never)

"""Compiling the programs' kernels before a lab serves its port.

On a machine with an empty kernel cache, numba compiles a program's controller kernels when
its robots first run it: seconds in which the lab's thread holds its lock, the world stands
still and the camera sends no frame, so the first trial after RUN ends with "no frame". The
lab runs every program once on a small world of its own first, with the same world options
and truths, so the kernels are compiled (or loaded from the cache) before anyone has the
port. C programs run from their source are left out: their build has a cache of its own.
"""

from __future__ import annotations

import numpy as np

from sim_backend.programs import ProgramRegistry
from sim_backend.programs.registry import C_PROGRAM_FACTORY
from sim_backend.world.config import TICKS_PER_SECOND, WorldConfig

from . import messages as m
from .live import WAKE_INTERVAL_S, LiveWorld
from .swarm import Swarm
from .truths import draw_truths

WARM_UIDS = (1, 2)
WARM_TICKS = 3  # ticks each program runs: its first steps compile everything it calls
RUN = m.ir_message(bytes(9), m.MSG_RUN)


def warm_programs(
    world: WorldConfig, registry: ProgramRegistry, *, truths: bool, seed: int
) -> list[str]:
    """Run one program per simulator controller of ``registry`` for a few ticks on a
    two-robot world like the lab's; returns the programs run. A program that cannot run is
    skipped: it fails at its own RUN, as it would have without this."""
    uids = np.array(WARM_UIDS)
    swarm = Swarm(uids, np.random.default_rng([seed, 1]), WAKE_INTERVAL_S)
    physical = draw_truths(swarm.motor_values, seed) if truths else None
    live = LiveWorld(world, uids, registry, truths=physical, seed=seed, swarm=swarm)
    everyone = np.ones(len(uids), dtype=bool)
    controllers: set[str] = set()
    warmed = []
    for bundle in registry:
        if bundle.controller == C_PROGRAM_FACTORY or bundle.controller in controllers:
            continue
        controllers.add(bundle.controller)
        try:
            live.install(bundle.program.image)
            live.receive(RUN, everyone, live.t_s)
            live.advance_to(live.t_s + WARM_TICKS / TICKS_PER_SECOND)
        except Exception:  # noqa: BLE001 (any failure of a user's controller: see the docstring)
            continue
        warmed.append(bundle.name)
    return warmed

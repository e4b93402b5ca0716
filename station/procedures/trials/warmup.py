"""Loading the compiled kernels a trial will use, before a virtual lab in this process films it.

The first use of a kernel in a process loads it from numba's cache (or compiles it), holding
the interpreter for about a second. A virtual lab started in this process for a trial (``trial
match --real virtual``, the demo) would spend that second with its camera and the station's
tracking stalled, just after RUN, when its robots start the program: at 10x real time ten lab
seconds lost and robots reported lost. ``warm_kernels`` pays it before the lab starts.
"""

from __future__ import annotations

import numpy as np

from ohc_protocol.messages import Message, MessageType
from sim_backend.programs import ProgramRegistry
from sim_backend.virtual_lab.live import LiveWorld
from sim_backend.virtual_lab.swarm import Swarm
from sim_backend.virtual_lab.truths import draw_truths
from sim_backend.world.config import TICKS_PER_SECOND
from sim_backend.world.world import World
from station.procedures.trials.backends import sim_world_config
from station.procedures.trials.ensemble import simulator_bundle
from station.procedures.trials.spec import TrialSpec

ROBOTS = 2
UIDS = (1, 2)


def warm_kernels(spec: TrialSpec, registry: ProgramRegistry) -> None:
    """Run the spec's program a few ticks in a batched world (step by step and fused) and on
    two physical lab robots (their senses too), so that its kernels are loaded."""
    bundle = simulator_bundle(spec, registry)
    config = sim_world_config(spec).model_copy(update={"robots": ROBOTS})
    world = World(config, runs=1)
    world.attach(bundle.make_controller(**spec.sim.controller))
    world.step()
    world.run(1)
    swarm = Swarm(np.array(UIDS), np.random.default_rng(0), 8.0)
    truths = draw_truths(swarm.motor_values, 0)
    live = LiveWorld(config, UIDS, registry, truths=truths, swarm=swarm)
    live.install(bundle.program.image)
    live.receive(Message.command(MessageType.RUN).to_bytes(), np.ones(ROBOTS, bool), 0.0)
    live.advance_to(3 / TICKS_PER_SECOND)

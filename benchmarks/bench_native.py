"""Speed of C programs in the world: the native CS-CPVM against the vectorised one.

Robot-ticks per second of the same study world run by the CS-CPVM's C source in the host
runtime (sim_backend/native) and by the vectorised Python controller (a figure to read, not
a test). Cases: the thesis study batched (100 runs x 30 robots, all threads), one run of
1,000 robots (the thesis's density), and one run of 100 robots on one thread, the size of
Kilombo's published-class figure (9.3 M robot-steps/s, single thread, in
spec/swarm-algorithms.md). Builds and compilation happen before timing; each figure is the
best of three runs, and the one-thread case also gives its rate of process CPU time. Then
the breakdown of the 100-robot case: where a robot-tick's CPU time goes, phase by phase of
the compiled step loop (see ``timed_steps``), and the C phase of the minimal program
firmware/hello.c in the same world (the runtime's own share: image swaps, deliveries,
outputs). Ends with one JSON line per case; the 100-robot line carries the breakdown.
``--quick`` runs short versions.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from sim_backend.controllers.pvm import PVMConfig, PVMController
from sim_backend.native.controller import NativeController
from sim_backend.native.thesis import native_pvm_controller
from sim_backend.programs.builds import FIRMWARE
from sim_backend.world import engine
from sim_backend.world.ccall import call_c
from sim_backend.world.config import ArenaConfig, CommsConfig, WorldConfig
from sim_backend.world.packing import I_TIMED, W_TICKS_PER_STEP, tick_of
from sim_backend.world.world import World

THESIS_ARENA = (1113.0, 889.0)
THESIS_ROBOTS = 30
KILOMBO_100_ROBOTS = 9.3e6
REPEATS = 3
PHASES = ("grid", "light", "messages", "C program", "motion", "contacts")


def world_config(robots: int) -> WorldConfig:
    """The study's world with messages and noise on, the arena scaled to the thesis density."""
    scale = math.sqrt(robots / THESIS_ROBOTS)
    arena = ArenaConfig(width_mm=THESIS_ARENA[0] * scale, height_mm=THESIS_ARENA[1] * scale)
    return WorldConfig(
        robots=robots, arena=arena, comms=CommsConfig(distance_noise_mm=10, msg_success=0.8), seed=1
    )


def rate(make_controller, robots: int, runs: int, ticks: int) -> tuple[float, float]:
    """Robot-ticks per second of ``ticks`` ticks, of wall and of process CPU time, each the
    best of ``REPEATS`` fresh worlds (the machine is shared), after a warm-up run that
    builds and compiles."""
    warm = World(world_config(robots), runs=min(runs, 2))
    warm.attach(make_controller())
    warm.run(5)
    wall, cpu = [], []
    for _ in range(REPEATS):
        world = World(world_config(robots), runs=runs)
        world.attach(make_controller())
        start, start_cpu = time.perf_counter(), time.process_time()
        world.run(ticks)
        wall.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    return robots * runs * ticks / min(wall), robots * runs * ticks / min(cpu)


@intrinsic
def cycles(typingctx):
    """The processor's cycle counter (the time-stamp counter on x86; 0 where there is none)."""

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.IntType(64), [])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.readcyclecounter")
        return builder.call(fn, [])

    return types.int64(), codegen


@numba.njit
def timed_steps(step_fn, io, step0, steps, x, y, th, ct, st, image, wp, ip, senses, curves, rng, next_slot, offers, out_msg, out_type, light, inbox_count, inbox_data, inbox_type, inbox_dist, inbox_crc, cell_of, start, order, motors, profiles, moving, spent):  # fmt: skip
    """engine.run_fused_c's steps of run 0 (a program without an after-motion hook), phase
    by phase through the engine's own kernels; each phase's cycles are added to ``spent``."""
    dummy = np.zeros((1, 1))
    timed = ip[I_TIMED] != 0
    for step in range(step0, step0 + steps):
        tick = tick_of(step, wp[W_TICKS_PER_STEP], timed)
        msg_tick = engine.message_tick(step, wp, ip)
        t0 = cycles()
        engine.grid_run(0, x, y, wp, ip, cell_of, start, order)
        t1 = cycles()
        engine.light_run(
            0,
            step * wp[W_TICKS_PER_STEP] / 31.0,
            x,
            y,
            ct,
            st,
            dummy,
            image,
            wp,
            ip,
            senses,
            rng,
            light,
        )
        t2 = cycles()
        engine.messages_run(0, msg_tick, x, y, wp, ip, senses, curves, rng, next_slot, offers, out_msg, out_type, inbox_count, inbox_data, inbox_type, inbox_dist, inbox_crc, cell_of, start, order)  # fmt: skip
        t3 = cycles()
        call_c(step_fn, io, 0, tick)
        t4 = cycles()
        engine.motion_run(0, x, y, th, ct, st, motors, profiles, wp, ip, moving)
        t5 = cycles()
        engine.contacts_run(0, x, y, motors, wp, ip, moving, cell_of, start, order)
        t6 = cycles()
        spent[0] += t1 - t0
        spent[1] += t2 - t1
        spent[2] += t3 - t2
        spent[3] += t4 - t3
        spent[4] += t5 - t4
        spent[5] += t6 - t5


def phase_times(make_controller, robots: int, ticks: int) -> tuple[np.ndarray, World]:
    """CPU ns per robot-tick of each phase over ``ticks`` ticks of one run (the replica's CPU
    time shared out in proportion to the phases' cycles), and the world it ran."""
    world = World(world_config(robots))
    world.attach(make_controller())
    runner = world.c_runner
    if runner.after_motion[0] != 0:
        raise RuntimeError("the breakdown replica has no after-motion hook")
    w, spent = world, np.zeros(len(PHASES), np.int64)
    begin = time.process_time()
    timed_steps(
        int(runner.step[0]), runner.io.ctypes.data, 0, ticks, w.x, w.y, w.th, w.ct, w.st,
        w.image, w.wp, w.ip, w.senses, w.curves, w.rng, w.next_slot, w.offers, w.out_msg, w.out_type, w.light,
        w.inbox_count, w.inbox_data, w.inbox_type, w.inbox_dist, w.inbox_crc, w.cell_of,
        w.start, w.order, w.motors, w.profiles, w.moving, spent,
    )  # fmt: skip
    cpu_ns = (time.process_time() - begin) * 1e9 / (robots * ticks)
    share = spent / spent.sum() if spent.sum() > 0 else np.full(len(PHASES), np.nan)
    return share * cpu_ns, world


def breakdown(robots: int, ticks: int) -> dict[str, float]:
    """Per-phase CPU ns per robot-tick of the CS-CPVM world (checked against the engine: the
    replica must end where ``World.run`` ends), and the C phase of firmware/hello.c."""
    cs_cpvm = lambda: native_pvm_controller(algorithm="cs-cpvm")  # noqa: E731
    hello = lambda: NativeController(FIRMWARE / "hello.c")  # noqa: E731
    phase_times(cs_cpvm, robots, 5)  # compiles the replica
    ns, replica = phase_times(cs_cpvm, robots, ticks)
    engine_world = World(world_config(robots))
    engine_world.attach(cs_cpvm())
    engine_world.run(ticks)
    for name in ("x", "y", "th", "disp", "light"):
        if not np.array_equal(getattr(replica, name), getattr(engine_world, name)):
            raise RuntimeError(f"the breakdown replica's {name} differs from the engine's")
    hello_ns, _ = phase_times(hello, robots, ticks)
    figures = {name: round(float(v), 1) for name, v in zip(PHASES, ns, strict=True)}
    figures["total"] = round(float(ns.sum()), 1)
    figures["C program (hello.c)"] = round(float(hello_ns[PHASES.index("C program")]), 1)
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short runs (a smoke test)")
    args = parser.parse_args()
    threads = numba.get_num_threads()
    cases = [
        ("thesis_batched", 30, 100, 1550 if args.quick else 15500, threads),
        ("one_run_1000", 1000, 1, 310 if args.quick else 3100, threads),
        ("one_run_100_one_thread", 100, 1, 1550 if args.quick else 15500, 1),
    ]
    lines = []
    for name, robots, runs, ticks, case_threads in cases:
        numba.set_num_threads(case_threads)
        native, native_cpu = rate(
            lambda: native_pvm_controller(algorithm="cs-cpvm"), robots, runs, ticks
        )
        vectorised, vectorised_cpu = rate(
            lambda: PVMController(PVMConfig(algorithm="cs-cpvm")), robots, runs, ticks
        )
        line = {
            "bench": name,
            "robots": robots,
            "runs": runs,
            "threads": case_threads,
            "native_robot_ticks_per_s": round(native),
            "vectorised_robot_ticks_per_s": round(vectorised),
        }
        text = f"native {native / 1e6:6.2f} M, vectorised {vectorised / 1e6:6.2f} M robot-ticks/s"
        if case_threads == 1:  # one thread: CPU time is the core's work, whatever the load
            line["native_robot_ticks_per_cpu_s"] = round(native_cpu)
            line["vectorised_robot_ticks_per_cpu_s"] = round(vectorised_cpu)
            text += f" (of CPU time: {native_cpu / 1e6:.2f} M, {vectorised_cpu / 1e6:.2f} M)"
        print(f"{name:24s} {robots:5d} robots x {runs:3d} runs, {case_threads} thread(s): {text}")
        lines.append(line)
    anchor, anchor_cpu = (
        lines[-1][k] for k in ("native_robot_ticks_per_s", "native_robot_ticks_per_cpu_s")
    )
    print(
        f"Kilombo's figure at 100 robots on one thread: {KILOMBO_100_ROBOTS / 1e6:.1f} M "
        f"robot-steps/s; native here {anchor / 1e6:.2f} M ({anchor / KILOMBO_100_ROBOTS:.0%}), "
        f"of CPU time {anchor_cpu / 1e6:.2f} M ({anchor_cpu / KILOMBO_100_ROBOTS:.0%})"
    )
    figures = breakdown(100, cases[-1][3])
    numba.set_num_threads(threads)
    parts = ", ".join(f"{k} {v:.1f}" for k, v in figures.items() if k != "total")
    print(
        f"breakdown of one_run_100_one_thread, CPU ns per robot-tick: {parts}; "
        f"total {figures['total']:.1f} ({1e3 / figures['total']:.1f} M robot-ticks/s of CPU)"
    )
    lines[-1]["breakdown_cpu_ns_per_robot_tick"] = figures
    for line in lines:
        print(json.dumps(line))


if __name__ == "__main__":
    main()

"""The compiled per-step kernels of the world: sense (light, messages), then act (motion, contacts).

A step of run r: ``sense_run`` brings the spatial grid up to the poses at the start of the
step, reads every robot's light sensor and delivers the messages whose slot the message
tick reaches; the controller runs its loop once; ``act_run`` moves every robot by its motor
values and resolves contacts (and walls). A step is one kilo_tick under our rules, and its
message tick is the step's own; a timed step (Kilombo's) lasts ``time_step_s``, its loops
see kilo_ticks = floor(t x 31), and its messages go out at the end of the step, with the
step's tick, for the next loops (``message_tick``). ``run_fused`` loops both around a
compiled per-robot controller kernel for many steps (``run_fused_c`` around a C
program's per-run entry points); ``sense_all`` / ``act_all`` serve
controllers stepped from Python. Both paths consume each run's random stream in the same
order, so they give identical results.
"""

from __future__ import annotations

import math
import os

# The parallel kernels run on numba's OpenMP layer. By default its idle threads spin between
# two parallel calls, and a world sampled every few ticks makes thousands of short calls:
# spinning then costs twice to four times the kernels' own CPU, and more wall time on a
# loaded machine. Passive waiting (unless the user chose otherwise) is read when OpenMP
# starts, at the first parallel call, after this import.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numba  # noqa: E402
import numpy as np  # noqa: E402

from sim_backend.world.ccall import call_c
from sim_backend.world.comms import deliver_messages
from sim_backend.world.config import TICKS_PER_SECOND
from sim_backend.world.contacts import push_pairs, resolve_contacts
from sim_backend.world.grid import refresh_grid
from sim_backend.world.jit import NO_REFCOUNT
from sim_backend.world.light import CALLABLE, field_at, quantise
from sim_backend.world.motion import advance_pose, advance_pose_kilombo
from sim_backend.world.obstacles import keep_out
from sim_backend.world.packing import (
    I_COLS,
    I_CONTACTS,
    I_FIELD,
    I_MOTORS,
    I_OBSTACLES,
    I_PAIR_PUSHES,
    I_PASSES,
    I_ROWS,
    I_TIMED,
    I_USE_GRID,
    I_WALLS,
    KILOMBO,
    S_LIGHT_NOISE,
    W_CELL,
    W_COS_LEG,
    W_DIAMETER,
    W_HALF_H,
    W_HALF_W,
    W_PIVOT,
    W_PUSH,
    W_SENSOR_OFFSET,
    W_SIN_LEG,
    W_TICKS_PER_STEP,
    tick_of,
)
from sim_backend.world.rng import normal

TWO_PI = 2.0 * math.pi


@numba.njit(cache=True, inline="always", error_model="numpy")
def message_tick(step, wp, ip):
    """The kilo_ticks against which step ``step``'s deliveries test the transmit slots: the
    step's own, or (timed steps) the previous step's, whose end sent them (-1: none)."""
    timed = ip[I_TIMED] != 0
    if not timed:
        return step
    if step == 0:
        return -1
    return tick_of(step - 1, wp[W_TICKS_PER_STEP], True)


@numba.njit(**NO_REFCOUNT)
def grid_run(r, x, y, wp, ip, cell_of, start, order):
    """Run r's spatial grid brought up to its poses (when the world uses one)."""
    if ip[I_USE_GRID] != 0:
        refresh_grid(
            x[r], y[r], wp[W_HALF_W], wp[W_HALF_H], wp[W_CELL], ip[I_COLS], ip[I_ROWS],
            cell_of[r], start[r], order[r],
        )  # fmt: skip


@numba.njit(**NO_REFCOUNT)
def light_run(r, t, x, y, ct, st, light_true, image, wp, ip, senses, rng, light):
    """Every robot's light reading of run r at ``t`` s (get_ambientlight()), its own noise included."""
    code = ip[I_FIELD]
    width = 2.0 * wp[W_HALF_W]
    height = 2.0 * wp[W_HALF_H]
    off = wp[W_SENSOR_OFFSET]
    for i in range(x.shape[1]):
        noise = senses[r, i, S_LIGHT_NOISE]
        if code == CALLABLE:
            value = light_true[r, i]
        else:
            sx = x[r, i] + off * ct[r, i]
            sy = y[r, i] + off * st[r, i]
            value = field_at(code, image, width, height, sx, sy, t)
        if noise > 0.0:
            value += noise * normal(rng, r)
        light[r, i] = quantise(value)


@numba.njit(**NO_REFCOUNT)
def messages_run(r, msg_tick, x, y, wp, ip, senses, curves, rng, next_slot, offers, out_msg, out_type, inbox_count, inbox_data, inbox_type, inbox_dist, inbox_crc, cell_of, start, order):  # fmt: skip
    """Run r's message deliveries of the step whose message tick is ``msg_tick``."""
    deliver_messages(
        msg_tick, r, x[r], y[r], next_slot[r], offers[r], out_msg[r], out_type[r], wp, ip, senses[r],
        curves, rng, inbox_count[r], inbox_data[r], inbox_type[r], inbox_dist[r], inbox_crc[r],
        ip[I_USE_GRID] != 0, ip[I_COLS], ip[I_ROWS], cell_of[r], start[r], order[r],
    )  # fmt: skip


@numba.njit(**NO_REFCOUNT)
def sense_run(r, step, x, y, th, ct, st, light_true, image, wp, ip, senses, curves, rng, next_slot, offers, out_msg, out_type, light, inbox_count, inbox_data, inbox_type, inbox_dist, inbox_crc, cell_of, start, order):  # fmt: skip
    """Run r at the start of step ``step``: grid, light readings, message deliveries."""
    msg_tick = message_tick(step, wp, ip)
    grid_run(r, x, y, wp, ip, cell_of, start, order)
    t = step * wp[W_TICKS_PER_STEP] / TICKS_PER_SECOND
    light_run(r, t, x, y, ct, st, light_true, image, wp, ip, senses, rng, light)
    messages_run(r, msg_tick, x, y, wp, ip, senses, curves, rng, next_slot, offers, out_msg, out_type, inbox_count, inbox_data, inbox_type, inbox_dist, inbox_crc, cell_of, start, order)  # fmt: skip


@numba.njit(**NO_REFCOUNT)
def motion_run(r, x, y, th, ct, st, motors, profiles, wp, ip, moving):
    """Every robot of run r moved by its motors (headings kept in (-pi, pi])."""
    kilombo_motors = ip[I_MOTORS] == KILOMBO
    for i in range(x.shape[1]):
        if kilombo_motors:
            nx, ny, nth, nc, ns, mv = advance_pose_kilombo(
                x[r, i], y[r, i], th[r, i], ct[r, i], st[r, i], motors[r, i, 0], motors[r, i, 1],
                profiles, r, i, wp[W_PIVOT], wp[W_COS_LEG], wp[W_SIN_LEG],
            )  # fmt: skip
        else:
            nx, ny, nth, nc, ns, mv = advance_pose(
                x[r, i], y[r, i], th[r, i], ct[r, i], st[r, i], motors[r, i, 0], motors[r, i, 1],
                profiles, r, i, wp[W_PIVOT], wp[W_COS_LEG], wp[W_SIN_LEG],
            )  # fmt: skip
        if nth > math.pi:
            nth -= TWO_PI
        elif nth <= -math.pi:
            nth += TWO_PI
        x[r, i], y[r, i], th[r, i], ct[r, i], st[r, i] = nx, ny, nth, nc, ns
        moving[r, i] = 1 if mv else 0


@numba.njit(**NO_REFCOUNT)
def contacts_run(r, x, y, motors, wp, ip, moving, cell_of, start, order):
    """Run r's body contacts and walls after the motion, by the world's contact rule."""
    walls = ip[I_WALLS] != 0
    if ip[I_CONTACTS] == KILOMBO:
        push_pairs(
            x[r], y[r], motors[r], wp[W_DIAMETER], wp[W_PUSH], wp[W_HALF_W], wp[W_HALF_H], walls,
            ip[I_PAIR_PUSHES] == 2, ip[I_USE_GRID] != 0, ip[I_COLS], ip[I_ROWS], cell_of[r],
            start[r], order[r],
        )  # fmt: skip
    else:
        resolve_contacts(
            x[r], y[r], moving[r], wp[W_DIAMETER], wp[W_PUSH], wp[W_HALF_W], wp[W_HALF_H],
            ip[I_PASSES], ip[I_USE_GRID] != 0, ip[I_COLS], ip[I_ROWS], cell_of[r], start[r],
            order[r], walls,
        )  # fmt: skip
    if ip[I_OBSTACLES] > 0:
        keep_out(x[r], y[r], 0.5 * wp[W_DIAMETER], wp, ip)


@numba.njit(**NO_REFCOUNT)
def act_run(r, x, y, th, ct, st, motors, profiles, wp, ip, moving, cell_of, start, order):
    """Run r at the end of a step: move every robot by its motors, then contacts and walls."""
    motion_run(r, x, y, th, ct, st, motors, profiles, wp, ip, moving)
    contacts_run(r, x, y, motors, wp, ip, moving, cell_of, start, order)


@numba.njit(cache=True, error_model="numpy")
def sense_all(step, x, y, th, ct, st, light_true, image, wp, ip, senses, curves, rng, next_slot, offers, out_msg, out_type, light, inbox_count, inbox_data, inbox_type, inbox_dist, inbox_crc, cell_of, start, order):  # fmt: skip
    """sense_run for every run, at the start of step ``step``."""
    for r in range(x.shape[0]):
        sense_run(r, step, x, y, th, ct, st, light_true, image, wp, ip, senses, curves, rng, next_slot, offers, out_msg, out_type, light, inbox_count, inbox_data, inbox_type, inbox_dist, inbox_crc, cell_of, start, order)  # fmt: skip


@numba.njit(cache=True, error_model="numpy")
def act_all(x, y, th, ct, st, motors, profiles, wp, ip, moving, cell_of, start, order):
    """act_run for every run."""
    for r in range(x.shape[0]):
        act_run(r, x, y, th, ct, st, motors, profiles, wp, ip, moving, cell_of, start, order)


# Not cached: its ``kernel`` argument is a dispatcher, which numba's cache cannot match across
# processes (each process added an entry, and re-saving the grown index could fail).
@numba.njit(parallel=True, error_model="numpy")
def run_fused(kernel, step0, steps, x, y, th, ct, st, image, wp, ip, senses, curves, rng, next_slot, offers, out_msg, out_type, light, inbox_count, inbox_data, inbox_type, inbox_dist, inbox_crc, cell_of, start, order, motors, profiles, moving, disp, uid, calibration, cstate, cparams):  # fmt: skip
    """``steps`` steps of every run with a compiled per-robot controller ``kernel``."""
    runs, n = x.shape
    dummy = np.zeros((1, 1))
    timed = ip[I_TIMED] != 0
    per_step = wp[W_TICKS_PER_STEP]
    for r in numba.prange(runs):  # runs are independent: own arrays and random stream
        for step in range(step0, step0 + steps):
            tick = tick_of(step, per_step, timed)
            sense_run(r, step, x, y, th, ct, st, dummy, image, wp, ip, senses, curves, rng, next_slot, offers, out_msg, out_type, light, inbox_count, inbox_data, inbox_type, inbox_dist, inbox_crc, cell_of, start, order)  # fmt: skip
            for i in range(n):
                tx, state, mt = kernel(
                    tick, r, i, light, inbox_count, inbox_data, inbox_type, inbox_dist,
                    cstate, cparams, uid, calibration, motors, out_msg,
                )  # fmt: skip
                offers[r, i] = tx
                disp[r, i] = state
                out_type[r, i] = mt
            act_run(r, x, y, th, ct, st, motors, profiles, wp, ip, moving, cell_of, start, order)


@numba.njit(cache=True, parallel=True, error_model="numpy")
def run_fused_c(step_fns, after_fns, io, copy_of_run, step0, steps, x, y, th, ct, st, image, wp, ip, senses, curves, rng, next_slot, offers, out_msg, out_type, light, inbox_count, inbox_data, inbox_type, inbox_dist, inbox_crc, cell_of, start, order, motors, profiles, moving):  # fmt: skip
    """``steps`` steps of every run with a C program: one call per run per step (interface.CRunner)."""
    runs = x.shape[0]
    dummy = np.zeros((1, 1))
    timed = ip[I_TIMED] != 0
    per_step = wp[W_TICKS_PER_STEP]
    for r in numba.prange(runs):  # runs are independent; each C library copy takes its lock
        c = copy_of_run[r]
        for step in range(step0, step0 + steps):
            tick = tick_of(step, per_step, timed)
            sense_run(r, step, x, y, th, ct, st, dummy, image, wp, ip, senses, curves, rng, next_slot, offers, out_msg, out_type, light, inbox_count, inbox_data, inbox_type, inbox_dist, inbox_crc, cell_of, start, order)  # fmt: skip
            call_c(step_fns[c], io, r, tick)
            act_run(r, x, y, th, ct, st, motors, profiles, wp, ip, moving, cell_of, start, order)
            if after_fns[c] != 0:
                call_c(after_fns[c], io, r, tick)

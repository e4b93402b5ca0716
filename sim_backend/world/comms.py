"""Infrared messages: who hears whom, per-reception loss, distance estimates, kilolib CRCs.

A robot transmits when the kilo_ticks of a step reach its next slot (then the slot moves on
by ``period`` ticks; the first slot is its phase). Every robot within the communication radius
(centre to centre) whose straight path from the sender crosses no obstacle receives it, each reception succeeding independently with probability
``msg_success`` (the disc model) or with ``msg_success`` times a reception curve measured on
real Kilobots (the measured model). It arrives with ``estimate_distance()``, ours:
coefficient * (d - 33) + 33 plus Gaussian noise, as an integer mm, never below 33; Kilombo's:
alpha * (d - 34) + 34 plus noise, floored at 0 and cut to 8 bits. The measured model bends
the linear estimate so that it saturates near 100 mm, as kilolib's distance tables do. Each
message is the kilolib 12 bytes (9 data, type, CRC-16/MCRF4XX); with our delivery a receiver
drops a message whose CRC does not match, as kilolib does; Kilombo checks none.

Each receiver has its own message model (``senses``, ``packing.S_*``): its share of
messages heard (``msg_success`` by default), its estimate's bias and noise (0 and
``distance_noise_mm``), and optionally its own curve (a measured robot's: reception, bias and
spread of its estimate against true distance, linear between points, nothing heard past the
last), which then replaces the world's model for that robot (its share heard is then 1 and
its estimate's noise the curve's spread).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ohc_protocol.crc import CRC_TABLE, INITIAL_VALUE
from ohc_protocol.messages import DATA_BYTES
from sim_backend.world.grid import row_span
from sim_backend.world.jit import NO_REFCOUNT
from sim_backend.world.obstacles import segment_blocked
from sim_backend.world.packing import (
    C_BIAS,
    C_MM,
    C_P,
    C_SPREAD,
    I_DELIVERY,
    I_DISTANCE,
    I_MEASURED,
    I_OBSTACLES,
    I_PERIOD,
    KILOMBO,
    S_CURVE,
    S_DIST_BIAS,
    S_DIST_NOISE,
    S_P_SUCCESS,
    W_DIST_COEFF,
    W_DIST_NOISE,
    W_RADIUS,
    W_REACH,
)
from sim_backend.world.rng import normal, uniform

MIN_DISTANCE_MM = 33
KILOMBO_CONTACT_MM = 34.0  # Kilombo's distance of touching robots (two 17 mm radii)
# Reception probability against centre distance (mm), measured on 25 Kilobots on a 5 cm
# grid (0.96 at 50 mm, 0.92 at 100 mm, 0.78 at 141 mm, about none at 150 mm), interpolated
# linearly and held flat below the first point; no reception past the last.
MEASURED_DISTANCE_MM = np.array([33.0, 50.0, 100.0, 141.4, 150.0, 160.0])
MEASURED_RECEPTION = np.array([0.96, 0.96, 0.92, 0.78, 0.02, 0.0])
MEASURED_RANGE_MM = float(MEASURED_DISTANCE_MM[-1])
# The measured model's estimate: linear up to the knee, then saturating towards the ceiling.
SATURATION_KNEE_MM = 80.0
SATURATION_CEILING_MM = 100.0


@numba.njit(cache=True, inline="always", error_model="numpy")
def message_crc_kernel(data, msg_type):
    """The kilolib CRC of one message (9 data bytes then the type byte)."""
    crc = INITIAL_VALUE
    for k in range(DATA_BYTES):
        crc = (crc >> 8) ^ CRC_TABLE[(crc ^ data[k]) & 0xFF]
    crc = (crc >> 8) ^ CRC_TABLE[(crc ^ msg_type) & 0xFF]
    return crc & 0xFFFF


@numba.njit(cache=True, inline="always", error_model="numpy")
def measured_reception(d):
    """The measured reception probability at centre distance ``d`` (mm)."""
    xs, ps = MEASURED_DISTANCE_MM, MEASURED_RECEPTION
    if d <= xs[0]:
        return ps[0]
    for k in range(1, xs.size):
        if d <= xs[k]:
            w = (d - xs[k - 1]) / (xs[k] - xs[k - 1])
            return ps[k - 1] + w * (ps[k] - ps[k - 1])
    return 0.0


@numba.njit(cache=True, inline="always", error_model="numpy")
def saturate(est):
    """The measured model's distance estimate: linear to the knee, then towards 100 mm."""
    if est <= SATURATION_KNEE_MM:
        return est
    span = SATURATION_CEILING_MM - SATURATION_KNEE_MM
    return SATURATION_CEILING_MM - span * math.exp(-(est - SATURATION_KNEE_MM) / span)


@numba.njit(cache=True, inline="always", error_model="numpy")
def estimate_distance(d, r, rng, wp, ip, bias=0.0, noise=-1.0):
    """estimate_distance() of a reception at true distance d (mm), as the rules define it,
    moved by the receiver's ``bias`` (mm), with its ``noise`` (sd; negative: the world's)."""
    kilombo = ip[I_DISTANCE] == KILOMBO
    contact = KILOMBO_CONTACT_MM if kilombo else MIN_DISTANCE_MM
    est = wp[W_DIST_COEFF] * (d - contact) + contact
    if ip[I_MEASURED] != 0:
        est = saturate(est)
    est += bias
    if noise < 0.0:
        noise = wp[W_DIST_NOISE]
    if noise > 0.0:
        est += noise * normal(rng, r)
    if kilombo:
        return (int(est) if est > 0.0 else 0) & 0xFF
    return int(est) if est > MIN_DISTANCE_MM else MIN_DISTANCE_MM


@numba.njit(cache=True, inline="always", error_model="numpy")
def curve_at(curve, row, points, d):
    """One row of a robot's curve (``curves[i]``) at true distance d: linear between its
    ``points`` distances, held flat before the first and after the last."""
    xs = curve[C_MM]
    if d <= xs[0]:
        return curve[row, 0]
    for k in range(1, points):
        if d <= xs[k]:
            w = (d - xs[k - 1]) / (xs[k] - xs[k - 1])
            return curve[row, k - 1] + w * (curve[row, k] - curve[row, k - 1])
    return curve[row, points - 1]


@numba.njit(cache=True, inline="always", error_model="numpy")
def heard_estimate(d, r, rng, wp, ip, sense, curve):
    """The receiver's estimate of a message heard at true distance d, by its own model."""
    points = int(sense[S_CURVE])
    if points == 0:
        return estimate_distance(d, r, rng, wp, ip, sense[S_DIST_BIAS], sense[S_DIST_NOISE])
    est = d + sense[S_DIST_BIAS] + curve_at(curve, C_BIAS, points, d)
    spread = curve_at(curve, C_SPREAD, points, d)
    if spread > 0.0:
        est += spread * normal(rng, r)
    return int(est) if est > MIN_DISTANCE_MM else MIN_DISTANCE_MM


@numba.njit(cache=True, inline="always", error_model="numpy")
def reception(d, wp, ip, sense, curve):
    """The chance the receiver hears a message sent from true distance d (mm); -1 out of its
    range (no draw is taken then)."""
    p_success = sense[S_P_SUCCESS]
    points = int(sense[S_CURVE])
    if points > 0:
        if d > curve[C_MM, points - 1]:
            return -1.0
        return p_success * curve_at(curve, C_P, points, d)
    if ip[I_MEASURED] != 0:
        return p_success * measured_reception(d)
    if d * d >= wp[W_RADIUS] * wp[W_RADIUS]:
        return -1.0
    return p_success


@numba.njit(cache=True, inline="always", error_model="numpy")
def _receive(j, i, d, r, rng, out_msg, out_type, crc, wp, ip, senses, curves, inbox_count, inbox_data, inbox_type, inbox_dist, inbox_crc):  # fmt: skip
    """One reception of robot j's message by robot i at true distance d (mm)."""
    p_success = reception(d, wp, ip, senses[i], curves[i])
    if p_success < 0.0:
        return
    if p_success < 1.0 and uniform(rng, r) >= p_success:
        return
    k = inbox_count[i]
    if k >= inbox_dist.shape[1]:
        return
    est_i = heard_estimate(d, r, rng, wp, ip, senses[i], curves[i])
    for b in range(DATA_BYTES):
        inbox_data[i, k, b] = out_msg[j, b]
    inbox_type[i, k] = out_type[j]
    inbox_dist[i, k] = est_i
    inbox_crc[i, k] = crc
    if ip[I_DELIVERY] != KILOMBO and message_crc_kernel(inbox_data[i, k], inbox_type[i, k]) != crc:
        return  # kilolib drops a message whose CRC does not match
    inbox_count[i] = k + 1


@numba.njit(**NO_REFCOUNT)
def deliver_messages(msg_tick, r, x, y, next_slot, offers, out_msg, out_type, wp, ip, senses, curves, rng, inbox_count, inbox_data, inbox_type, inbox_dist, inbox_crc, use_grid, cols, rows, cell_of, start, order):  # fmt: skip
    """Fill run r's inboxes with the messages of robots whose slot ``msg_tick`` reaches."""
    n = x.size
    inbox_count[:] = 0
    radius = wp[W_REACH]  # the farthest any robot hears (its own curve, or the world's model)
    r2 = radius * radius
    period = ip[I_PERIOD]
    check_crc = ip[I_DELIVERY] != KILOMBO
    walled = ip[I_OBSTACLES] > 0
    for j in range(n):
        if msg_tick < next_slot[j]:
            continue
        next_slot[j] += period
        if not offers[j]:
            continue
        crc = message_crc_kernel(out_msg[j], out_type[j]) if check_crc else 0
        if use_grid:
            c = cell_of[j]
            cx = c % cols
            cy = c // cols
            for ny in range(max(cy - 1, 0), min(cy + 2, rows)):
                first, end = row_span(start, cols, ny, cx)
                for k in range(first, end):
                    i = order[k]
                    if i == j:
                        continue
                    dx = x[i] - x[j]
                    dy = y[i] - y[j]
                    d2 = dx * dx + dy * dy
                    if d2 < r2 and not (walled and segment_blocked(x[j], y[j], x[i], y[i], wp, ip)):
                        _receive(j, i, math.sqrt(d2), r, rng, out_msg, out_type, crc, wp, ip, senses, curves, inbox_count, inbox_data, inbox_type, inbox_dist, inbox_crc)  # fmt: skip
        else:
            for i in range(n):
                if i == j:
                    continue
                dx = x[i] - x[j]
                dy = y[i] - y[j]
                d2 = dx * dx + dy * dy
                if d2 < r2 and not (walled and segment_blocked(x[j], y[j], x[i], y[i], wp, ip)):
                    _receive(j, i, math.sqrt(d2), r, rng, out_msg, out_type, crc, wp, ip, senses, curves, inbox_count, inbox_data, inbox_type, inbox_dist, inbox_crc)  # fmt: skip


def message_bytes(data: np.ndarray, msg_type: int, crc: int) -> bytes:
    """The 12 bytes of a kilolib message: 9 data, type, CRC low byte first."""
    return bytes(np.asarray(data, dtype=np.uint8)) + bytes([msg_type, crc & 0xFF, crc >> 8])

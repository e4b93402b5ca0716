"""Infrared messages: who hears whom, per-reception loss, distance estimates, kilolib CRCs.

A robot offers its outgoing message every ``period`` ticks at its own phase. Every robot
within the communication radius (centre to centre) receives it, each reception succeeding
independently with probability ``msg_success``; it arrives with ``estimate_distance()``:
coefficient * (d - 33) + 33 plus Gaussian noise, as an integer mm, never below 33. Each
message is the kilolib 12 bytes (9 data, type, CRC-16/MCRF4XX); a receiver drops a message
whose CRC does not match, as kilolib does.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ohc_protocol.crc import CRC_TABLE, INITIAL_VALUE
from sim_backend.world.rng import normal, uniform

MSG_BYTES = 9
MIN_DISTANCE_MM = 33


@numba.njit(cache=True, inline="always", error_model="numpy")
def message_crc_kernel(data, msg_type):
    """The kilolib CRC of one message (9 data bytes then the type byte)."""
    crc = INITIAL_VALUE
    for k in range(MSG_BYTES):
        crc = (crc >> 8) ^ CRC_TABLE[(crc ^ data[k]) & 0xFF]
    crc = (crc >> 8) ^ CRC_TABLE[(crc ^ msg_type) & 0xFF]
    return crc & 0xFFFF


@numba.njit(cache=True, inline="always", error_model="numpy")
def _receive(
    j,
    i,
    d,
    r,
    rng,
    out_msg,
    out_type,
    crc,
    p_success,
    noise,
    coeff,
    inbox_count,
    inbox_data,
    inbox_type,
    inbox_dist,
    inbox_crc,
):
    """One reception of robot j's message by robot i at true distance d (mm)."""
    if p_success < 1.0 and uniform(rng, r) >= p_success:
        return
    k = inbox_count[i]
    if k >= inbox_dist.shape[1]:
        return
    est = coeff * (d - MIN_DISTANCE_MM) + MIN_DISTANCE_MM
    if noise > 0.0:
        est += noise * normal(rng, r)
    est_i = int(est) if est > MIN_DISTANCE_MM else MIN_DISTANCE_MM
    for b in range(MSG_BYTES):
        inbox_data[i, k, b] = out_msg[j, b]
    inbox_type[i, k] = out_type[j]
    inbox_dist[i, k] = est_i
    inbox_crc[i, k] = crc
    if message_crc_kernel(inbox_data[i, k], inbox_type[i, k]) != crc:
        return  # kilolib drops a message whose CRC does not match
    inbox_count[i] = k + 1


@numba.njit(cache=True, error_model="numpy")
def deliver_messages(
    tick,
    r,
    x,
    y,
    phase,
    period,
    offers,
    out_msg,
    out_type,
    radius,
    p_success,
    noise,
    coeff,
    rng,
    inbox_count,
    inbox_data,
    inbox_type,
    inbox_dist,
    inbox_crc,
    use_grid,
    cols,
    rows,
    cell_of,
    start,
    order,
):
    """Fill run r's inboxes with the messages offered this tick (positions at tick start)."""
    n = x.size
    inbox_count[:] = 0
    r2 = radius * radius
    for j in range(n):
        if not offers[j] or (tick - phase[j]) % period != 0:
            continue
        crc = message_crc_kernel(out_msg[j], out_type[j])
        if use_grid:
            c = cell_of[j]
            cx = c % cols
            cy = c // cols
            for ny in range(max(cy - 1, 0), min(cy + 2, rows)):
                for nx in range(max(cx - 1, 0), min(cx + 2, cols)):
                    nc = ny * cols + nx
                    for k in range(start[nc], start[nc + 1]):
                        i = order[k]
                        if i == j:
                            continue
                        dx = x[i] - x[j]
                        dy = y[i] - y[j]
                        d2 = dx * dx + dy * dy
                        if d2 < r2:
                            _receive(
                                j,
                                i,
                                math.sqrt(d2),
                                r,
                                rng,
                                out_msg,
                                out_type,
                                crc,
                                p_success,
                                noise,
                                coeff,
                                inbox_count,
                                inbox_data,
                                inbox_type,
                                inbox_dist,
                                inbox_crc,
                            )
        else:
            for i in range(n):
                if i == j:
                    continue
                dx = x[i] - x[j]
                dy = y[i] - y[j]
                d2 = dx * dx + dy * dy
                if d2 < r2:
                    _receive(
                        j,
                        i,
                        math.sqrt(d2),
                        r,
                        rng,
                        out_msg,
                        out_type,
                        crc,
                        p_success,
                        noise,
                        coeff,
                        inbox_count,
                        inbox_data,
                        inbox_type,
                        inbox_dist,
                        inbox_crc,
                    )


def message_bytes(data: np.ndarray, msg_type: int, crc: int) -> bytes:
    """The 12 bytes of a kilolib message: 9 data, type, CRC low byte first."""
    return bytes(np.asarray(data, dtype=np.uint8)) + bytes([msg_type, crc & 0xFF, crc >> 8])

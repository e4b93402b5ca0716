"""Figures of the virtual lab's model, run on a virtual clock (no pty, no sleeping).

1. Passes needed to program 30 robots with a full 220-page image at 0%, 5%, 20% IR loss,
   with kilogui's 130 ms pacing, and the lab time that implies (pages x 130 ms per pass).
   The bootloader needs all 22 parts of a page in one pass, so a page reaches a robot whole
   with probability (1 - loss)^22 per pass.
2. Speed of the vectorised swarm against the same robots handled one by one (a ratio).

Usage: python benchmarks/bench_virtual_lab.py [--quick]
"""

from __future__ import annotations

import argparse
import time
from functools import reduce

import numpy as np

from sim_backend.virtual_lab.firmware import OHCFirmware
from sim_backend.virtual_lab.messages import ir_message
from sim_backend.virtual_lab.swarm import Swarm

PACE_S = 0.130


def packet(kind: int, payload: bytes) -> bytes:
    """A 132-byte OHC packet built from the spec: 0x55, type, payload, XOR."""
    body = bytes([0x55, kind]) + payload.ljust(129, b"\x00")
    return body + bytes([reduce(lambda a, b: a ^ b, body, 0)])


def upload_passes(robots: int, pages: int, loss: float, max_passes: int, seed: int = 0):
    """Passes until every robot runs the new image (or ``max_passes``), and pages written."""
    swarm = Swarm(np.arange(1, robots + 1), np.random.default_rng(seed), 8.0)
    firmware = OHCFirmware(swarm, np.random.default_rng(seed + 1), loss, 0.117, 0.01)
    image = np.random.default_rng(seed + 2).integers(0, 256, pages * 128, dtype=np.uint8)
    frames = [packet(2, bytes([pages]) + bytes(8) + b"\x82")]
    frames += [
        packet(4, bytes([n]) + image[n * 128 : (n + 1) * 128].tobytes()) for n in range(pages)
    ]
    t = 0.0
    firmware.feed(packet(2, bytes(9) + b"\x80"), t)  # BOOT for 10 s: reaches everyone
    t += 10.0
    passes = 0
    while passes < max_passes:
        passes += 1
        for frame in frames:
            firmware.advance(t)
            firmware.feed(frame, t)
            t += PACE_S
        firmware.advance(t)
        if swarm.boot_completed.all():
            break
    firmware.advance(t)
    done = bool(swarm.boot_completed.all())
    exact = done and bool((swarm.flash[:, : pages * 128] == image).all())
    written = swarm.boot.written[:, :pages].mean()
    return passes, done, exact, written


def vectorised_ratio(robots: int, messages: int) -> tuple[float, float]:
    """Seconds per message for the whole swarm at once and for robots one by one."""
    rng = np.random.default_rng(0)
    whole = Swarm(np.arange(1, robots + 1), rng, 8.0)
    singles = [Swarm(np.array([i + 1]), rng, 8.0) for i in range(robots)]
    stream = [ir_message(bytes(9), t) for t in (0x88, 0x85, 0x87, 0x86)] * (messages // 4)
    heard = np.ones(robots, dtype=bool)
    start = time.perf_counter()
    for k, message in enumerate(stream):
        whole.receive(message, heard, float(k))
    vectorised = (time.perf_counter() - start) / len(stream)
    one = np.ones(1, dtype=bool)
    start = time.perf_counter()
    for k, message in enumerate(stream):
        for single in singles:
            single.receive(message, one, float(k))
    looped = (time.perf_counter() - start) / len(stream)
    return vectorised, looped


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smoke run: fewer pages and passes")
    args = parser.parse_args()
    robots, pages, max_passes = (30, 20, 40) if args.quick else (30, 220, 60)
    print(f"upload of {pages} pages to {robots} robots, {PACE_S * 1000:.0f} ms pacing:")
    for loss in (0.0, 0.05, 0.20):
        start = time.perf_counter()
        passes, done, exact, written = upload_passes(robots, pages, loss, max_passes)
        floor_s = (pages + 1) * PACE_S
        outcome = "all robots programmed" if done else f"NOT done, {written:.1%} pages written"
        print(
            f"  loss {loss:4.0%}: {passes:3d} passes, {outcome}{', image exact' if exact else ''}; "
            f"lab time {passes * floor_s:7.1f} s (one pass {floor_s:.1f} s, "
            f"page whole per pass {(1 - loss) ** 22:.1%}); computed in {time.perf_counter() - start:.1f} s"
        )
    for n in (30, 300) if not args.quick else (30,):
        vec, loop = vectorised_ratio(n, 200 if args.quick else 800)
        print(
            f"swarm of {n}: {vec * 1e6:.0f} us per message vectorised, {loop * 1e6:.0f} us one by one "
            f"({loop / vec:.1f}x)"
        )


if __name__ == "__main__":
    main()

"""How fast emulated Kilobots run: emulated robot-seconds per wall second.

Every robot runs the same busy loop (tests/sim_backend/emulation/avr/busy.c, built with
avr-gcc) on its own emulated ATmega328P at 8 MHz. Three figures per robot count, measured in
the same run on one core:

- ``lab``: the live world with ``emulate=True`` (boards, lock-step quanta, the world's motion
  and sensing each tick): what a ``virtual-lab --emulate`` can sustain;
- ``boards``: the boards alone in lock-step (no world);
- ``simavr``: one board run by simavr's own loop without quanta or the board's I/O (the
  floor), scaled to the same robot count.

``robot_s_per_wall_s`` is emulated robot-seconds per wall second; ``lab_s_per_wall_s`` the
time scale the lab could keep up with (1.0 = real time). IR messaging is not emulated yet,
so the busy loop has none. One JSON line per measurement.

Usage: python benchmarks/bench_emulated.py [--robots 1 10 30] [--seconds 2] [--quick]
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ohc_protocol.messages import Message, MessageType
from sim_backend.emulation.binding import missing
from sim_backend.emulation.boards import FREQUENCY_HZ, Boards
from sim_backend.programs import builtin_registry
from sim_backend.virtual_lab.live import LiveWorld
from sim_backend.world.config import WorldConfig

BUSY = (
    Path(__file__).resolve().parents[1] / "tests" / "sim_backend" / "emulation" / "avr" / "busy.c"
)


def busy_image(folder: Path) -> bytes:
    """The busy loop's flash image (raw bytes from 0x0000)."""
    elf, image = folder / "busy.elf", folder / "busy.bin"
    subprocess.run(
        ["avr-gcc", "-mmcu=atmega328p", "-Os", "-DF_CPU=8000000UL", str(BUSY), "-o", str(elf)],
        check=True,
    )
    subprocess.run(["avr-objcopy", "-O", "binary", str(elf), str(image)], check=True)
    return image.read_bytes()


def bench_lab(image: bytes, robots: int, seconds: float) -> dict:
    world = WorldConfig(formation={"kind": "grid", "spacing_mm": 120.0})
    live = LiveWorld(world, list(range(1, robots + 1)), builtin_registry(), emulate=True)
    try:
        live.install(image)
        live.receive(Message.command(MessageType.RUN).to_bytes(), np.ones(robots, bool), 0.1)
        live.advance_to(0.5)
        start, began = live.t_s, time.perf_counter()
        live.advance_to(start + seconds)
        wall = time.perf_counter() - began
        emulated = live.t_s - start
    finally:
        live.close()
    return figures("lab", robots, emulated, wall)


def bench_boards(image: bytes, robots: int, seconds: float) -> dict:
    boards = Boards(robots)
    try:
        flash = np.tile(np.frombuffer(image, np.uint8), (robots, 1))
        boards.load(np.arange(robots), flash, np.full((robots, 1024), 0xFF, np.uint8), 0)
        target = int(seconds * FREQUENCY_HZ)
        began = time.perf_counter()
        boards.run(np.ones(robots, bool), target)
        wall = time.perf_counter() - began
    finally:
        boards.close()
    return figures("boards", robots, seconds, wall)


def bench_simavr(image: bytes, robots: int, seconds: float) -> dict:
    boards = Boards(1)
    try:
        flash = np.frombuffer(image, np.uint8)[None]
        boards.load(np.arange(1), flash, np.full((1, 1024), 0xFF, np.uint8), 0)
        cycles = int(seconds * FREQUENCY_HZ)
        began = time.perf_counter()
        boards.run_alone(0, cycles)
        wall = time.perf_counter() - began
    finally:
        boards.close()
    # one core runs robots one after another: N robots take N times as long
    return figures("simavr", robots, seconds, wall * robots)


def figures(kind: str, robots: int, emulated_s: float, wall_s: float) -> dict:
    return {
        "kind": kind,
        "robots": robots,
        "emulated_s": round(emulated_s, 3),
        "wall_s": round(wall_s, 3),
        "robot_s_per_wall_s": round(robots * emulated_s / wall_s, 2),
        "lab_s_per_wall_s": round(emulated_s / wall_s, 3),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, nargs="+", default=[1, 10, 30])
    parser.add_argument("--seconds", type=float, default=2.0, help="emulated seconds per run")
    parser.add_argument("--quick", action="store_true", help="1 and 2 robots, 0.2 s: a smoke run")
    args = parser.parse_args(argv)
    if args.quick:
        args.robots, args.seconds = [1, 2], 0.2
    problem = missing() or (None if shutil.which("avr-gcc") else "avr-gcc not found")
    if problem:
        print(problem, file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as folder:
        image = busy_image(Path(folder))
    for robots in args.robots:
        for bench in (bench_simavr, bench_boards, bench_lab):
            print(json.dumps(bench(image, robots, args.seconds)), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

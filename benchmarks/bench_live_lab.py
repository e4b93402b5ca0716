"""How fast the live virtual lab runs, and where its time goes.

A lab of 30 robots at time scale K with the camera at 10 lab frames per second: the
program is uploaded and started through the pty with the OHC link, then the lab runs for a
few wall seconds. Printed per scale: lab seconds per wall second the world kept up with (its
ticks / 31 per wall second), the camera's frames rendered and dropped, and the wall time
spent per lab second in the world's kernels, the kilolib rules with the sensor layer, the
robots' controllers, rendering and JPEG encoding (one encode per rendered frame, as the
stream server does), and per frame for the last two. Timings are wall time inside each
part, so they include waiting for the GIL or a core when the machine is busy.
The last line is one JSON record per scale.

Usage: python benchmarks/bench_live_lab.py [--scales 10 20] [--seconds 8]
"""

from __future__ import annotations

import argparse
import json
import threading
import time
from collections import defaultdict
from contextlib import contextmanager

import cv2

from ohc_protocol.clock import LabClock
from ohc_protocol.link import OHCLink
from ohc_protocol.messages import Message, MessageType
from ohc_protocol.upload import UploadConfig, upload
from sim_backend.programs import builtin_registry
from sim_backend.virtual_lab import camera as camera_module
from sim_backend.virtual_lab import cohorts, live
from sim_backend.virtual_lab.lab import LiveLabConfig, VirtualLab
from sim_backend.world import world as world_module

SPENT: dict[str, float] = defaultdict(float)
LOCK = threading.Lock()


@contextmanager
def timed(part: str):
    """Add the wall time of the block to ``SPENT[part]`` (thread CPU would miss waits)."""
    start = time.perf_counter()
    try:
        yield
    finally:
        with LOCK:
            SPENT[part] += time.perf_counter() - start


def wrap(owner, name: str, part: str, after=None) -> None:
    """Time every call of ``owner.name`` under ``part`` (``after(result)`` runs untimed)."""
    original = getattr(owner, name)

    def timed_call(*args, **kwargs):
        with timed(part):
            result = original(*args, **kwargs)
        if after is not None:
            after(result)
        return result

    setattr(owner, name, timed_call)


def encode(image) -> None:
    with timed("encoding"):
        cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 80])


def instrument() -> None:
    wrap(world_module.World, "step", "world step")
    wrap(live.LiveWorld, "_decide", "programs + senses")
    wrap(cohorts.Cohort, "step", "controllers")
    wrap(camera_module.VirtualCamera, "render", "rendering", after=encode)


def warm_up() -> None:
    """Compile (or load) every kernel the live world uses, outside the measured windows."""
    import numpy as np

    from sim_backend.virtual_lab.swarm import Swarm
    from sim_backend.virtual_lab.truths import draw_truths
    from sim_backend.world.config import WorldConfig

    registry = builtin_registry()
    swarm = Swarm(np.array([1, 2]), np.random.default_rng(0), 8.0)
    truths = draw_truths(swarm.motor_values, 0)
    world = live.LiveWorld(WorldConfig(), [1, 2], registry, truths=truths, swarm=swarm)
    world.install(registry.get("s-cpvm").program.image)
    world.receive(Message.command(MessageType.RUN).to_bytes(), np.ones(2, bool), 0.0)
    world.advance_to(1.0)


def measure(scale: float, seconds: float, robots: int) -> dict:
    config = LiveLabConfig(
        robots=robots, time_scale=scale, camera_fps=10.0, serve_camera=False, seed=1
    )
    program = builtin_registry().get("s-cpvm").program
    with VirtualLab(config) as lab, OHCLink(lab.port, clock=LabClock(scale)) as link:
        upload(link, program, UploadConfig(passes=4, bootload_s=1.0))
        link.broadcast(Message.command(MessageType.RUN), 1.0)
        states = lab.status()["states"]
        if states != {"RUNNING": robots}:
            print(f"x{scale:g}: not every robot runs the program: {states}", flush=True)
        SPENT.clear()
        first = lab.status()
        wall0 = time.perf_counter()
        time.sleep(seconds)
        wall = time.perf_counter() - wall0
        last = lab.status()
    lab_s = (last["world_tick"] - first["world_tick"]) / 31.0
    rendered = last["camera"]["frames_rendered"] - first["camera"]["frames_rendered"]
    dropped = last["camera"]["frames_dropped"] - first["camera"]["frames_dropped"]
    spent = defaultdict(float, {part: 1e3 * v / lab_s for part, v in SPENT.items()})  # ms/lab s
    per_lab_s = {
        "world kernels": spent["world step"] - spent["programs + senses"],
        "kilolib rules + senses": spent["programs + senses"] - spent["controllers"],
        "controllers": spent["controllers"],
        "rendering": spent["rendering"],
        "encoding": spent["encoding"],
    }
    per_frame = {
        part: round(SPENT[part] * 1e3 / max(rendered, 1), 1) for part in ("rendering", "encoding")
    }
    return {
        "bench": "live_lab",
        "robots": robots,
        "time_scale": scale,
        "wall_s": round(wall, 2),
        "lab_s": round(lab_s, 2),
        "lab_s_per_wall_s": round(lab_s / wall, 2),
        "frames_rendered": rendered,
        "frames_dropped": dropped,
        "camera_fps_achieved": round(rendered / lab_s, 2),
        "wall_ms_per_lab_s": {part: round(value, 2) for part, value in per_lab_s.items()},
        "wall_ms_per_frame": per_frame,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scales", type=float, nargs="+", default=[10.0, 20.0])
    parser.add_argument("--seconds", type=float, default=8.0, help="wall seconds per scale")
    parser.add_argument("--robots", type=int, default=30)
    args = parser.parse_args()
    warm_up()
    instrument()
    records = []
    for scale in args.scales:
        record = measure(scale, args.seconds, args.robots)
        records.append(record)
        print(
            f"x{scale:g}: {record['lab_s_per_wall_s']} lab s per wall s, camera "
            f"{record['camera_fps_achieved']}/10 fps ({record['frames_dropped']} dropped); "
            f"wall ms per lab s: {record['wall_ms_per_lab_s']}, per frame: "
            f"{record['wall_ms_per_frame']}",
            flush=True,
        )
    print(json.dumps(records))


if __name__ == "__main__":
    main()

"""A trial on the virtual backend end to end: how many lab seconds per wall second, and where
the time goes.

A virtual lab of 30 robots (camera at 10 lab frames per second, robots on a grid clear of
the corner tags, so the station can calibrate the arena from the first frame) runs in its
own process as a real lab would; the station in this process
runs a 500 lab-second trial of S-CPVM on it through the pty (upload, RUN, pause) and the
HTTP MJPEG stream (decoding, tracking, the trajectory and the recording). Printed: lab
seconds per wall second over the whole trial (upload included), the camera frames the
station tracked per lab second (the lab drops what nobody keeps up with), and the station's
wall time per lab second in decoding, tracking, the recording and the trajectory. With
``--in-process`` the lab runs in this process instead (one GIL for both sides).
The last line is one JSON record.

Usage: python benchmarks/bench_lab.py [--time-scale 8] [--lab-s 500] [--robots 30] [--quick]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench_live_lab import SPENT, wrap  # the same wall-time accounting as the lab's bench


def instrument() -> None:
    """Time the station's stages: decoding, tracking, recording, writing the trajectory."""
    from station.trials import runner, trajectory
    from vision_tracker import pipeline, sources

    wrap(sources.MjpegStreamSource, "_frame", "decoding")
    wrap(pipeline.TrackingPipeline, "process", "tracking")
    wrap(runner._Recorder, "log", "recording")
    wrap(trajectory.TrajectoryWriter, "add", "trajectory")


def lab_config(robots: int, scale: float):
    """The lab: robots on a 100 mm grid (clear of the corner tags), 10 camera frames per lab s."""
    from sim_backend.virtual_lab.lab import LiveLabConfig
    from sim_backend.world.config import FormationConfig, MotionConfig, WorldConfig

    world = WorldConfig(
        motion=MotionConfig(preset="kilobot"),
        formation=FormationConfig(kind="grid", spacing_mm=100.0),
    )
    return LiveLabConfig(robots=robots, time_scale=scale, seed=1, camera_fps=10.0, world=world)


def serve_lab(folder: Path, robots: int, scale: float) -> None:
    """Run the lab (this process is the lab's): write its lab file, serve until terminated."""
    import signal

    from sim_backend.virtual_lab.lab import VirtualLab

    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    with VirtualLab(lab_config(robots, scale)) as lab:
        lab.write_description(folder / "lab.json.part")
        (folder / "lab.json.part").rename(folder / "lab.json")
        while True:
            time.sleep(1.0)


def start_lab(folder: Path, robots: int, scale: float) -> subprocess.Popen:
    """The lab in its own process; returns once its lab file exists."""
    command = [sys.executable, __file__, "--serve-lab", str(folder), "--robots", str(robots)]
    process = subprocess.Popen(command + ["--time-scale", str(scale)])
    deadline = time.monotonic() + 120
    while not (folder / "lab.json").exists():
        if process.poll() is not None or time.monotonic() > deadline:
            raise SystemExit("the virtual lab did not start")
        time.sleep(0.1)
    return process


def measure(scale: float, lab_s: float, robots: int, in_process: bool) -> dict:
    from station.real_backend import VirtualBackend
    from station.trials.runner import run_trial
    from station.trials.spec import trial_spec_from_dict

    spec = trial_spec_from_dict(
        {"program": "s-cpvm", "duration_s": lab_s, "sample_hz": 10, "robots": {"count": robots}}
    )
    with tempfile.TemporaryDirectory() as folder:
        lab = None if in_process else start_lab(Path(folder), robots, scale)
        try:
            if in_process:
                options = lab_config(robots, scale).model_dump()
                backend = VirtualBackend(lab_options=options, notify=lambda text: None)
            else:
                backend = VirtualBackend(Path(folder) / "lab.json", notify=lambda text: None)
            with backend:
                SPENT.clear()
                wall0 = time.perf_counter()
                lab0 = backend.clock.now()
                result = run_trial(backend, spec, Path(folder) / "out")
                wall = time.perf_counter() - wall0
                elapsed_lab = backend.clock.now() - lab0
                frames = backend._feed.frames_seen
                decoded = frames + backend._feed.frames_skipped
        finally:
            if lab is not None:
                lab.terminate()
                lab.wait(30)
    per_lab_s = {part: round(1e3 * spent / elapsed_lab, 1) for part, spent in SPENT.items()}
    per_frame = {
        "decoding": round(1e3 * SPENT["decoding"] / max(decoded, 1), 1),
        "tracking": round(1e3 * SPENT["tracking"] / max(frames, 1), 1),
    }
    return {
        "bench": "virtual_trial",
        "robots": robots,
        "lab_s": round(elapsed_lab, 1),
        "wall_s": round(wall, 1),
        "speedup": round(elapsed_lab / wall, 2),
        "time_scale": scale,
        "lab": "in-process" if in_process else "own process",
        "frames_tracked_per_lab_s": round(frames / elapsed_lab, 2),
        "frames_skipped_by_the_station": decoded - frames,
        "samples": result.samples,
        "station_wall_ms_per_lab_s": per_lab_s,
        "station_wall_ms_per_frame": per_frame,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--time-scale", type=float, default=8.0)
    parser.add_argument("--lab-s", type=float, default=500.0, help="trial duration (lab s)")
    parser.add_argument("--robots", type=int, default=30)
    parser.add_argument("--in-process", action="store_true", help="run the lab in this process")
    parser.add_argument("--quick", action="store_true", help="a smoke run: 30 lab s, 10 robots")
    parser.add_argument("--serve-lab", type=Path, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.quick:
        args.lab_s, args.robots = 30.0, 10
    if args.serve_lab is not None:
        serve_lab(args.serve_lab, args.robots, args.time_scale)
        return
    instrument()
    record = measure(args.time_scale, args.lab_s, args.robots, args.in_process)
    print(
        f"x{args.time_scale:g} ({record['lab']}): {record['speedup']} lab s per wall s over "
        f"{record['lab_s']} lab s; {record['frames_tracked_per_lab_s']} of 10 camera frames "
        f"tracked per lab s; station wall ms per lab s: {record['station_wall_ms_per_lab_s']}, "
        f"per frame: {record['station_wall_ms_per_frame']}",
        flush=True,
    )
    print(json.dumps(record))


if __name__ == "__main__":
    main()

"""A trial on the virtual backend end to end: how many lab seconds per wall second, and where
the time goes.

A virtual lab of 30 robots (camera at 10 lab frames per second, robots on a grid clear of
the corner tags, so the station can calibrate the arena from the first frame) runs in its
own process as a real lab would; the station in this process runs a 500 lab-second trial
of S-CPVM on it through the pty (upload, RUN, pause) and the HTTP MJPEG stream (decoding,
tracking, the trajectory and the recording). Printed: lab seconds per wall second over the
whole trial (upload included); the camera frames the station received and tracked per lab
second (the lab's camera drops what its process cannot render in time, the stream what the
station does not read in time, the station what it cannot track in time); the CPU each side
spent: the station per frame (decoding, tracking: its own threads' CPU, OpenCV on one thread
in both processes) and per lab second (recording, trajectory), each process in all per frame;
and from those, the time scale two idle cores could carry with every one of the 10 frames per
lab second tracked (each process's whole CPU counted per frame, so the estimate errs low).
CPU time holds on a busy machine where wall time does not. With ``--in-process`` the lab
runs in this process instead (one interpreter for both sides). Then the simulated side of a
matched trial of the same size: ``trial match``'s ensemble (50 runs, batched in one world's
kernels, from the robots' start poses, sampled at 10 per lab second) against the real
trial's wall time at that scale (500 lab s at 8x: 62.5 s). Each part ends with one JSON
record; ``--ensemble-only`` measures the ensemble alone.

The ``virtual_trial`` record also holds ``speedup`` (lab seconds per wall second),
``tracked_share`` (the frames the station tracked, of those the lab's camera rendered) and
``cpu_ms_per_frame``: the thread CPU of each stage per frame, from cheap counters around
its calls: ``render`` (the lab's camera), ``jpeg`` (its encoding), ``stream`` (writing the
parts to the socket), ``receive`` (the station reading them), ``decode``, ``track``
and ``recording`` (the Rerun log and the trajectory, per frame tracked).

Usage: python benchmarks/bench_lab.py [--time-scale 8] [--lab-s 500] [--robots 30] [--runs 50]
       [--quick] [--ensemble-only]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import threading
import time
from collections import defaultdict
from pathlib import Path

CAMERA_FPS = 10.0
CORES = 2
CPU: dict[str, float] = defaultdict(float)  # thread CPU seconds per stage
CALLS: dict[str, int] = defaultdict(int)
LOCK = threading.Lock()


def wrap(owner, name: str, part: str) -> None:
    """Count every call of ``owner.name`` and the CPU time of its thread under ``part``."""
    original = getattr(owner, name)

    def timed_call(*args, **kwargs):
        start = time.thread_time()
        try:
            return original(*args, **kwargs)
        finally:
            with LOCK:
                CPU[part] += time.thread_time() - start
                CALLS[part] += 1

    setattr(owner, name, timed_call)


def instrument() -> None:
    """Time the station's stages: receiving, decoding, tracking, recording, writing the
    trajectory."""
    from station.procedures.trials import runner, trajectory
    from vision_tracker import pipeline, sources

    wrap(sources.MjpegStreamSource, "_next_part", "receive")
    wrap(sources.MjpegStreamSource, "_frame", "decoding")
    wrap(pipeline.TrackingPipeline, "process", "tracking")
    wrap(runner._Recorder, "log", "recording")
    wrap(trajectory.TrajectoryWriter, "add", "trajectory")


def instrument_lab() -> None:
    """Time the lab's stages: rendering, JPEG encoding, writing the parts to the socket (the
    HTTP server's unbuffered writer)."""
    import socketserver

    from sim_backend.virtual_lab import camera, stream

    wrap(camera.VirtualCamera, "render", "render")
    wrap(stream.MjpegServer, "_encoded", "jpeg")
    wrap(socketserver._SocketWriter, "write", "stream")


LAB_COUNTERS = "lab_cpu.json"  # the lab process's counters, written as it ends


def lab_config(robots: int, scale: float):
    """The lab: robots on a 100 mm grid (clear of the corner tags), 10 camera frames per lab s."""
    from sim_backend.virtual_lab.lab import LiveLabConfig
    from sim_backend.world.config import FormationConfig, MotionConfig, WorldConfig

    world = WorldConfig(
        motion=MotionConfig(preset="kilobot"),
        formation=FormationConfig(kind="grid", spacing_mm=100.0),
    )
    return LiveLabConfig(
        robots=robots, time_scale=scale, seed=1, camera_fps=CAMERA_FPS, world=world
    )


def serve_lab(folder: Path, robots: int, scale: float) -> None:
    """Run the lab (this process is the lab's): write its lab file, serve until terminated."""
    import signal

    from sim_backend.virtual_lab.lab import VirtualLab

    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    instrument_lab()
    try:
        with VirtualLab(lab_config(robots, scale)) as lab:
            lab.write_description(folder / "lab.json.part")
            (folder / "lab.json.part").rename(folder / "lab.json")
            while True:
                time.sleep(1.0)
    finally:
        with LOCK:
            counters = {"cpu": dict(CPU), "calls": dict(CALLS)}
        (folder / LAB_COUNTERS).write_text(json.dumps(counters))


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


def process_cpu_s(pid: int | None) -> float:
    """CPU seconds (user + system) of a process so far: another's from /proc, or this one's."""
    if pid is None:
        usage = resource.getrusage(resource.RUSAGE_SELF)
        return usage.ru_utime + usage.ru_stime
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def measure(scale: float, lab_s: float, robots: int, in_process: bool) -> dict:
    from station.backend.real import VirtualBackend
    from station.procedures.trials.runner import run_trial
    from station.procedures.trials.spec import trial_spec_from_dict

    spec = trial_spec_from_dict(
        {"program": "s-cpvm", "duration_s": lab_s, "sample_hz": 10, "robots": {"count": robots}}
    )
    lab_counters = {"cpu": CPU, "calls": CALLS}  # in process: the same counters
    with tempfile.TemporaryDirectory() as folder:
        lab = None if in_process else start_lab(Path(folder), robots, scale)
        try:
            if in_process:
                options = lab_config(robots, scale).model_dump()
                backend = VirtualBackend(lab_options=options, notify=lambda text: None)
            else:
                backend = VirtualBackend(Path(folder) / "lab.json", notify=lambda text: None)
            with backend:
                CPU.clear()
                CALLS.clear()
                cpu0 = process_cpu_s(None), (process_cpu_s(lab.pid) if lab else 0.0)
                wall0, lab0 = time.perf_counter(), backend.clock.now()
                result = run_trial(backend, spec, Path(folder) / "out")
                wall, elapsed = time.perf_counter() - wall0, backend.clock.now() - lab0
                cpu1 = process_cpu_s(None), (process_cpu_s(lab.pid) if lab else 0.0)
        finally:
            if lab is not None:
                lab.terminate()
                lab.wait(30)
                counters = Path(folder) / LAB_COUNTERS
                if counters.exists():
                    lab_counters = json.loads(counters.read_text())
    tracked, received = CALLS["tracking"], CALLS["decoding"]
    split = frame_split(lab_counters, tracked)
    rendered = lab_counters["calls"].get("render", 0)
    station_ms_per_frame = {
        "decoding": 1e3 * CPU["decoding"] / max(CALLS["decoding"], 1),
        "tracking": 1e3 * CPU["tracking"] / max(tracked, 1),
    }
    lab_cpu_per_lab_s = (cpu1[1] - cpu0[1]) / elapsed if lab else None
    # the lab's CPU per frame the station received (an upper bound on its cost per frame)
    lab_ms_per_frame = None if lab is None else 1e3 * (cpu1[1] - cpu0[1]) / max(received, 1)
    # CPU seconds per lab second with every frame tracked: each process's CPU per frame (all
    # of it, fixed costs included, so an upper bound) times 10 frames per lab second
    station_ms_per_frame_all = 1e3 * (cpu1[0] - cpu0[0]) / max(tracked, 1)
    per_lab_s_full = CAMERA_FPS * station_ms_per_frame_all / 1e3
    if lab is not None:
        per_lab_s_full += CAMERA_FPS * lab_ms_per_frame / 1e3
    return {
        "bench": "virtual_trial",
        "robots": robots,
        "lab_s": round(elapsed, 1),
        "wall_s": round(wall, 1),
        "speedup": round(elapsed / wall, 2),
        "tracked_share": round(tracked / max(rendered, 1), 3),
        "frames_rendered": rendered,
        "frames_tracked": tracked,
        "cpu_ms_per_frame": split,
        "time_scale": scale,
        "lab": "in-process" if in_process else "own process",
        "frames_received_per_lab_s": round(received / elapsed, 2),
        "frames_tracked_per_lab_s": round(tracked / elapsed, 2),
        "samples": result.samples,
        "station_cpu_ms_per_frame": {k: round(v, 1) for k, v in station_ms_per_frame.items()},
        "station_cpu_ms_per_lab_s": {
            p: round(1e3 * CPU[p] / elapsed, 1) for p in ("recording", "trajectory")
        },
        "station_process_cpu_s_per_lab_s": round((cpu1[0] - cpu0[0]) / elapsed, 3),
        "station_cpu_ms_per_frame_tracked": round(station_ms_per_frame_all, 1),
        "lab_process_cpu_s_per_lab_s": None if lab is None else round(lab_cpu_per_lab_s, 3),
        "lab_cpu_ms_per_frame_received": None if lab is None else round(lab_ms_per_frame, 1),
        "full_rate_scale_on_2_idle_cores": None
        if lab is None
        else round(CORES / per_lab_s_full, 2),
    }


def frame_split(lab: dict, tracked: int) -> dict[str, float]:
    """Thread CPU ms per frame of each stage, lab side (per frame it rendered, encoded,
    sent) and station side (per frame it received, decoded, tracked)."""
    cpu, calls = lab["cpu"], lab["calls"]

    def per(part: str) -> float:
        return round(1e3 * cpu.get(part, 0.0) / max(calls.get(part, 0), 1), 2)

    recording_s = CPU["recording"] + CPU["trajectory"]
    return {
        "render": per("render"),
        "jpeg": per("jpeg"),
        "stream": per("stream"),
        "receive": round(1e3 * CPU["receive"] / max(CALLS["receive"], 1), 2),
        "decode": round(1e3 * CPU["decoding"] / max(CALLS["decoding"], 1), 2),
        "track": round(1e3 * CPU["tracking"] / max(tracked, 1), 2),
        "recording": round(1e3 * recording_s / max(tracked, 1), 2),
    }


def measure_ensemble(runs: int, robots: int, lab_s: float, scale: float) -> dict:
    """Wall and CPU time of ``trial match``'s ensemble: ``runs`` runs of S-CPVM, ``robots``
    robots, ``lab_s`` lab seconds, after one short run that loads the compiled kernels."""
    import numpy as np

    from sim_backend.programs import load_registry
    from sim_backend.world.config import WorldConfig
    from sim_backend.world.formation import initial_poses
    from sim_backend.world.rng import setup_generator
    from station.procedures.trials.ensemble import (
        StartPoses,
        ensemble_world,
        run_ensemble,
        sample_ticks,
    )
    from station.procedures.trials.spec import trial_spec_from_dict

    spec = trial_spec_from_dict(
        {"program": "s-cpvm", "duration_s": lab_s, "sample_hz": 10, "robots": {"count": robots}}
    )
    config = WorldConfig(robots=robots)
    poses = initial_poses(setup_generator(1, 0), robots, config.arena, config.formation, 33.0)
    start = StartPoses(0.0, np.arange(1, robots + 1), poses, 0.0, ())
    registry = load_registry()
    run_ensemble(ensemble_world(spec, start, 2, registry), 1.0, sample_ticks(spec))
    wall0, cpu0 = time.perf_counter(), process_cpu_s(None)
    world = ensemble_world(spec, start, runs, registry)
    table = run_ensemble(world, lab_s, sample_ticks(spec))
    wall, cpu = time.perf_counter() - wall0, process_cpu_s(None) - cpu0
    return {
        "bench": "ensemble",
        "runs": runs,
        "robots": robots,
        "lab_s": lab_s,
        "wall_s": round(wall, 1),
        "cpu_s": round(cpu, 1),
        "rows": len(table),
        "real_trial_wall_s": round(lab_s / scale, 1),
        "time_scale": scale,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--time-scale", type=float, default=8.0)
    parser.add_argument("--lab-s", type=float, default=500.0, help="trial duration (lab s)")
    parser.add_argument("--robots", type=int, default=30)
    parser.add_argument("--in-process", action="store_true", help="run the lab in this process")
    parser.add_argument("--runs", type=int, default=50, help="the ensemble's simulated runs")
    parser.add_argument("--quick", action="store_true", help="a smoke run: 30 lab s, 10 robots")
    parser.add_argument("--ensemble-only", action="store_true", help="measure the ensemble alone")
    parser.add_argument("--serve-lab", type=Path, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.quick:
        args.lab_s, args.robots, args.runs = 30.0, 10, 10
    import cv2

    cv2.setNumThreads(1)  # every stage's CPU on its own thread's clock (both processes)
    if args.serve_lab is not None:
        serve_lab(args.serve_lab, args.robots, args.time_scale)
        return
    if not args.ensemble_only:
        trial(args)
    e = measure_ensemble(args.runs, args.robots, args.lab_s, args.time_scale)
    print(
        f"ensemble: {e['runs']} runs x {e['robots']} robots x {e['lab_s']:g} lab s in "
        f"{e['wall_s']} s wall ({e['cpu_s']} s CPU), against {e['real_trial_wall_s']} s for "
        f"the real trial at x{e['time_scale']:g}",
        flush=True,
    )
    print(json.dumps(e))


def trial(args: argparse.Namespace) -> None:
    """The trial on the virtual backend: its line and its JSON record."""
    instrument()
    if args.in_process:
        instrument_lab()
    r = measure(args.time_scale, args.lab_s, args.robots, args.in_process)
    print(
        f"x{args.time_scale:g} ({r['lab']}): {r['speedup']} lab s per wall s over {r['lab_s']} "
        f"lab s; camera frames per lab s: {r['frames_received_per_lab_s']} received, "
        f"{r['frames_tracked_per_lab_s']} tracked (of {CAMERA_FPS:g}); station CPU ms per "
        f"frame {r['station_cpu_ms_per_frame']}, per lab s {r['station_cpu_ms_per_lab_s']}; "
        f"station process CPU {r['station_cpu_ms_per_frame_tracked']} ms per frame tracked, "
        f"lab process CPU s per lab s {r['lab_process_cpu_s_per_lab_s']} "
        f"({r['lab_cpu_ms_per_frame_received']} ms per frame received); every frame tracked, two idle "
        f"cores would carry x{r['full_rate_scale_on_2_idle_cores']}",
        flush=True,
    )
    print(
        f"speedup {r['speedup']}, tracked_share {r['tracked_share']} ({r['frames_tracked']} of "
        f"{r['frames_rendered']} frames rendered); CPU ms per frame {r['cpu_ms_per_frame']}; "
        f"load average {os.getloadavg()[0]:.1f}",
        flush=True,
    )
    print(json.dumps(r))


if __name__ == "__main__":
    main()

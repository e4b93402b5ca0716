"""End to end through the camera stream: render, serve as MJPEG, read back, track.

A lab process renders 30 (or --robots) moving robots at 1920x1080, 10 frames per lab
second, and publishes each frame to its MjpegServer at --fps frames per wall second (80 by
default: the lab 8 times faster than real time; 0 = as fast as it can). This process
reads the stream with MjpegStreamSource and tracks every frame it gets, as the station
would. Both processes run OpenCV on one thread. One JSON line per case (clean,
degraded): frames/s rendered by the lab, frames/s tracked here, the share of published
frames the reader never saw (dropped for being slow), the RMS position error (mm) of the
tracked robots against the truth, and the CPU cost per frame of each stage (render; serve:
encode and send; reader: read, decode and track) with the frames/s two cores could carry
end to end at that cost (a figure that holds on a busy machine, unlike the wall rates).

    python benchmarks/bench_stream.py [--quick] [--robots N] [--fps F] [--seconds S]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import time

import cv2
import numpy as np
from bench_tracker import calibrate, setup, start_state  # this script's folder is on the path

from sim_backend.virtual_lab.camera import CameraFrame, RobotPoses
from sim_backend.virtual_lab.stream import FramePublisher, MjpegServer
from vision_tracker.pipeline import TrackingPipeline
from vision_tracker.roster import Roster
from vision_tracker.sources import MjpegStreamSource

FRAME_S = 0.1  # lab seconds between frames (the lab's 10 frames/s)


def state_at(start: RobotPoses, k: int) -> RobotPoses:
    """Frame k of robots driving at 10 mm/s while turning at 0.3 rad/s (lab time k * 0.1 s)."""
    t = k * FRAME_S
    theta = start.theta_rad + 0.3 * t
    x = start.x_mm + (10 / 0.3) * (np.sin(theta) - np.sin(start.theta_rad))
    y = start.y_mm - (10 / 0.3) * (np.cos(theta) - np.cos(start.theta_rad))
    return RobotPoses(x, y, theta, start.tag_ids)


def lab(robots: int, degraded: bool, fps: float | None, pipe, stop) -> None:
    """The lab process: render and publish until told to stop, then report.

    It sends the frames rendered, the wall seconds, the CPU seconds of rendering (this
    thread) and of serving (the server's threads: encoding, sending), and frames encoded.
    """
    cv2.setNumThreads(1)
    camera, _, half_height = setup(degraded, band=False)
    start = start_state(robots, robots, half_height)
    publisher = FramePublisher()
    with MjpegServer(publisher) as server:
        pipe.send(server.url)
        began, cpu, render_cpu = time.perf_counter(), time.process_time(), 0.0
        k = 0
        while not stop.is_set():
            before = time.thread_time()
            image = camera.render(state_at(start, k), k)
            publisher.publish(CameraFrame(image, k * FRAME_S, k))
            render_cpu += time.thread_time() - before
            k += 1
            if fps:
                time.sleep(max(0.0, began + k / fps - time.perf_counter()))
        serve_cpu = time.process_time() - cpu - render_cpu
        pipe.send((k, time.perf_counter() - began, render_cpu, serve_cpu, server.frames_encoded))
        publisher.close()


def run_case(robots: int, degraded: bool, fps: float | None, seconds: float) -> dict:
    """Stream one case for ``seconds`` and measure both ends."""
    camera, layout, half_height = setup(degraded, band=False)
    start = start_state(robots, robots, half_height)
    pipeline = TrackingPipeline(
        calibrate(camera, layout, with_intrinsics=degraded), Roster.from_tags(list(range(robots)))
    )
    ours, theirs = multiprocessing.Pipe()
    stop = multiprocessing.Event()
    process = multiprocessing.Process(target=lab, args=(robots, degraded, fps, theirs, stop))
    process.start()
    url = ours.recv()
    errors, tracked, first, last = [], 0, None, None
    with MjpegStreamSource(url) as source:
        began, cpu = time.perf_counter(), time.process_time()
        for frame in source:
            result = pipeline.process(frame)
            first = frame.index if first is None else first
            last = frame.index
            tracked += 1
            truth = state_at(start, frame.index)
            seen = result.poses.state == 1
            uid = result.poses.uid[seen]
            errors.append(
                np.hypot(
                    result.poses.x_mm[seen] - truth.x_mm[uid],
                    result.poses.y_mm[seen] - truth.y_mm[uid],
                )
            )
            if time.perf_counter() - began > seconds:
                break
        elapsed, reader_cpu = time.perf_counter() - began, time.process_time() - cpu
    stop.set()
    rendered, lab_s, render_cpu, serve_cpu, encoded = ours.recv()
    process.join()
    error = np.concatenate(errors)
    render_ms, serve_ms = 1000 * render_cpu / rendered, 1000 * serve_cpu / encoded
    reader_ms = 1000 * reader_cpu / tracked
    return {
        "bench": "stream",
        "robots": robots,
        "degraded": degraded,
        "paced_fps": fps,
        "rendered_fps": round(rendered / lab_s, 1),
        "tracked_fps": round(tracked / elapsed, 1),
        "missed_fraction": round(1 - tracked / (last - first + 1), 3),
        "rms_mm": round(float(np.sqrt(np.mean(error**2))), 3),
        "render_cpu_ms": round(render_ms, 2),
        "serve_cpu_ms": round(serve_ms, 2),
        "reader_cpu_ms": round(reader_ms, 2),
        "two_core_fps": round(2000 / (render_ms + serve_ms + reader_ms), 1),
        "frames": tracked,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a smoke run: 2 s per case")
    parser.add_argument("--robots", type=int, default=30, help="robots in view")
    parser.add_argument("--fps", type=float, default=80.0, help="publish rate (0: unpaced)")
    parser.add_argument("--seconds", type=float, default=None, help="length of each case")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    seconds = args.seconds or (2.0 if args.quick else 10.0)
    for degraded in (False, True):
        print(json.dumps(run_case(args.robots, degraded, args.fps, seconds)), flush=True)


if __name__ == "__main__":
    main()

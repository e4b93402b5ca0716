"""Tracker speed and accuracy on rendered 1920x1080 frames of 30 and 100 moving robots.

Frames come from the virtual camera with 20 mm tags, at two scales: the whole 1113 x 889 mm
arena in view (about 1.17 px/mm), and 1.7 px/mm (the arena's width fills the frame, so the
frame shows a 635 mm band of it; the corner tags sit at that band's corners). For each
case the script prints one JSON line: frames/s of the tracking pipeline (detection with
region search, mapping, tracking), the frames/s of whole-frame detection alone for
comparison, and the RMS position (mm) and heading (degrees) errors of the seen robots
against the truth.
The pipeline tracks colour frames, every robot showing a random kilolib code (new each
frame), and reads the LEDs as it tracks (``pipeline_led_right``: share of seen robot-frames
read right); AprilTag 3 alone (pupil-apriltags, whole frame, one thread) on the grey of the
same frames in the same run is the peer its rate is read against (``apriltag3_fps``).
Goals: >= 30 frames/s with 30 robots; RMS <= 1 mm / 2 deg clean, <= 2 mm / 4 deg degraded.
Issue 25's goals at 1920x1080 with 30 robots, the whole arena in view: 250 frames/s clean
and 100 degraded (the last line: ``pipeline_fps_clean``, ``pipeline_fps_degraded``).

LED reading follows on colour renders of the same frames with every robot showing a random
kilolib code (all 64 equally likely, new each frame): the share of seen robot-frames whose
code was read right (goals: 99% clean, 95% degraded) and the reader's cost (ms per frame).

The camera's own costs follow, as a live lab streams frames: frames/s of the fast render
and of the whole-frame reference render, and the grey JPEG encode and decode times (ms)
and size (kB) at the stream's default quality. These are CPU seconds with OpenCV on one
thread, so they hold on a busy machine: the frame budget of one core.

    python benchmarks/bench_tracker.py [--quick] [--frames N] [--goals]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import cv2
import numpy as np

from sim_backend.virtual_lab.camera import (
    ArenaScene,
    CameraModel,
    Imaging,
    RobotPoses,
    VirtualCamera,
)
from sim_backend.virtual_lab.stream import DEFAULT_QUALITY
from vision_tracker.apriltag3 import AprilTag3Tags
from vision_tracker.arena import ArenaLayout, Intrinsics, calibrate_arena
from vision_tracker.led_reader import LedConfig, LedReader, code_levels
from vision_tracker.pipeline import TrackingPipeline
from vision_tracker.roster import Roster
from vision_tracker.tag_detector import DetectorConfig, TagDetector

FPS = 30.0
CLEAN_LIGHT = Imaging()
DEGRADED_LIGHT = Imaging(blur_sigma_px=1.0, noise_sigma=5.0, vignetting=0.3, light_gradient=0.2)
DEGRADED_LENS = dict(tilt_deg=3.0, yaw_deg=2.0, dist_coeffs=(-0.08, 0.02, 0, 0, 0))
BAND_PX_PER_MM = 1.7
BAND_CORNERS = ((-506.5, -270.0), (506.5, -270.0), (506.5, 270.0), (-506.5, 270.0))


def setup(degraded: bool, band: bool) -> tuple[VirtualCamera, ArenaLayout, float]:
    """The camera, the corner layout and the half-height (mm) of the area robots may use."""
    imaging = DEGRADED_LIGHT if degraded else CLEAN_LIGHT
    lens = DEGRADED_LENS if degraded else {}
    if not band:
        model = CameraModel(fit_margin=1.08 if degraded else 1.04, **lens)
        return VirtualCamera(model, imaging=imaging), ArenaLayout(), 320.0
    scene = ArenaScene(corner_tag_centres_mm=BAND_CORNERS)
    tilt = {**lens, "tilt_deg": 1.0} if degraded else {}
    model = CameraModel(focal_px=BAND_PX_PER_MM * 1500.0 * (0.97 if degraded else 1.0), **tilt)
    layout = ArenaLayout(corner_tags=dict(zip(scene.corner_tag_ids, BAND_CORNERS, strict=True)))
    return VirtualCamera(model, scene=scene, imaging=imaging), layout, 240.0


def start_state(n: int, seed: int, half_height_mm: float) -> RobotPoses:
    """n robots on a jittered grid over the arena, random headings, tags 0..n-1."""
    rng = np.random.default_rng(seed)
    gx, gy = np.meshgrid(
        np.linspace(-440, 440, 10), np.linspace(-half_height_mm, half_height_mm, 10)
    )
    cells = np.column_stack([gx.ravel(), gy.ravel()])[rng.permutation(100)[:n]]
    pos = cells + rng.uniform(-10, 10, (n, 2))
    return RobotPoses(pos[:, 0], pos[:, 1], rng.uniform(-np.pi, np.pi, n), np.arange(n))


def trajectory(start: RobotPoses, frames: int) -> list[tuple[float, RobotPoses]]:
    """Robots driving at 10 mm/s while turning at 0.3 rad/s, sampled at 30 frames/s."""
    states = []
    for k in range(frames):
        t = k / FPS
        theta = start.theta_rad + 0.3 * t
        x = start.x_mm + (10 / 0.3) * (np.sin(theta) - np.sin(start.theta_rad))
        y = start.y_mm - (10 / 0.3) * (np.cos(theta) - np.cos(start.theta_rad))
        states.append((t, RobotPoses(x, y, theta, start.tag_ids)))
    return states


def calibrate(camera: VirtualCamera, layout: ArenaLayout, with_intrinsics: bool):
    """The arena calibration from an empty frame, as `kilostation calibrate arena` makes it."""
    empty = RobotPoses(np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0, np.int64))
    corner_ids = np.array(sorted(layout.corner_tags), dtype=np.int64)
    detector = TagDetector(DetectorConfig(max_tag_side_px=600))
    detections = detector.detect(camera.render(empty), expected=corner_ids)
    size = (camera.camera.width_px, camera.camera.height_px)
    intrinsics = None
    if with_intrinsics:
        intrinsics = Intrinsics(
            camera_matrix=camera.camera_matrix.tolist(),
            dist_coeffs=camera.dist_coeffs.tolist(),
            image_size=size,
        )
    return calibrate_arena(
        detections,
        size,
        layout=layout,
        intrinsics=intrinsics,
        camera_height_mm=None if with_intrinsics else camera.camera.height_mm,
        tag_height_mm=camera.scene.tag_height_mm,
    )


def run_case(robots: int, degraded: bool, band: bool, frames: int) -> dict:
    """Render a sequence, track it, and measure speed and errors."""
    camera, layout, half_height = setup(degraded, band)
    camera.seed = robots
    states = trajectory(start_state(robots, robots, half_height), frames)
    codes = np.random.default_rng(robots).integers(0, 64, (frames, robots))
    colour = colour_camera(camera)
    images = [colour.render(lit(state, codes[k]), k) for k, (_, state) in enumerate(states)]
    grey = [cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) for image in images]
    calibration = calibrate(camera, layout, with_intrinsics=degraded)
    px_per_mm = camera.camera_matrix[0, 0] / (camera.camera.height_mm - camera.scene.tag_height_mm)
    led = LedConfig(blur_mm=camera.imaging.blur_sigma_px / px_per_mm)
    roster = np.arange(robots)
    tracking_s, results = best_of(REPEATS, lambda: track(calibration, robots, led, images, states))
    detector = TagDetector()  # the pipeline's: auto, told which tags to expect as a full scan is
    whole_s, _ = best_of(1, lambda: [detector.detect(image, expected=roster) for image in grey])
    apriltag3 = AprilTag3Tags(DetectorConfig(detector="apriltag3"))
    apriltag3_s, _ = best_of(REPEATS, lambda: [apriltag3.detect(image) for image in grey])
    error_mm, error_rad, seen, led_right = [], [], 0, 0
    for k, (result, (_, state)) in enumerate(zip(results, states, strict=True)):
        mask = result.poses.state == 1
        uid = result.poses.uid[mask]
        led_right += int(np.sum(result.leds.code[mask] == codes[k][uid]))
        error_mm.append(
            np.hypot(
                result.poses.x_mm[mask] - state.x_mm[uid], result.poses.y_mm[mask] - state.y_mm[uid]
            )
        )
        error_rad.append(
            np.angle(np.exp(1j * (result.poses.theta_rad[mask] - state.theta_rad[uid])))
        )
        seen += int(mask.sum())
    mm, rad = np.concatenate(error_mm), np.concatenate(error_rad)
    return {
        "bench": "tracker",
        "robots": robots,
        "degraded": degraded,
        "fps": round(frames / tracking_s, 1),
        "apriltag3_fps": round(frames / apriltag3_s, 1),
        "pipeline_led_right": round(led_right / max(seen, 1), 4),
        "rms_mm": round(float(np.sqrt(np.mean(mm**2))), 3),
        "rms_deg": round(float(np.degrees(np.sqrt(np.mean(rad**2)))), 3),
        "whole_frame_detect_fps": round(frames / whole_s, 1),
        "seen_fraction": round(seen / (frames * robots), 3),
        "frames": frames,
        "px_per_mm": round(float(camera.camera_matrix[0, 0] / camera.camera.height_mm), 3),
        **led_accuracy(camera, calibration, states),
        **camera_costs(camera, states),
    }


REPEATS = 3  # timed runs of the pipeline and of AprilTag 3; the best counts


def best_of(repeats: int, work):
    """The shortest wall time of ``repeats`` runs of ``work()`` and the last run's result."""
    best, result = float("inf"), None
    for _ in range(repeats):
        began = time.perf_counter()
        result = work()
        best = min(best, time.perf_counter() - began)
    return best, result


def track(calibration, robots: int, led: LedConfig, images, states) -> list:
    """A fresh pipeline over colour images, reading LEDs as it tracks."""
    pipeline = TrackingPipeline(calibration, Roster.from_tags(list(range(robots))), led=led)
    return [
        pipeline.process_image(image, t_s) for image, (t_s, _) in zip(images, states, strict=True)
    ]


def colour_camera(camera: VirtualCamera) -> VirtualCamera:
    """The same camera filming in colour."""
    return VirtualCamera(
        camera.camera,
        scene=camera.scene,
        imaging=camera.imaging.model_copy(update={"colour": True}),
        seed=camera.seed,
    )


def lit(state: RobotPoses, codes: np.ndarray) -> RobotPoses:
    """The robots of ``state`` showing kilolib codes ``codes``."""
    return RobotPoses(
        state.x_mm, state.y_mm, state.theta_rad, state.tag_ids, led=code_levels(codes)
    )


def led_accuracy(camera: VirtualCamera, calibration, states) -> dict:
    """Share of robot-frames whose LED code is read right from colour renders with known
    random codes (at the true poses), and the reader's cost per frame."""
    colour = colour_camera(camera)
    px_per_mm = camera.camera_matrix[0, 0] / (camera.camera.height_mm - camera.scene.tag_height_mm)
    reader = LedReader(LedConfig(blur_mm=camera.imaging.blur_sigma_px / px_per_mm))
    rng = np.random.default_rng(camera.seed)
    right = total = 0
    reading_s = 0.0
    for k, (_, state) in enumerate(states):
        codes = rng.integers(0, 64, len(state.tag_ids))
        image = colour.render(lit(state, codes), k)
        poses = np.column_stack([state.x_mm, state.y_mm, state.theta_rad])
        began = time.perf_counter()
        reading = reader.read(image, calibration.to_pixels, poses)
        reading_s += time.perf_counter() - began
        right += int(np.sum(reading.code == codes))
        total += len(codes)
    return {
        "led_right": round(right / total, 4),
        "led_read_ms": round(1000 * reading_s / len(states), 2),
    }


def camera_costs(camera: VirtualCamera, states: list[tuple[float, RobotPoses]]) -> dict:
    """CPU cost of filming: render (fast and reference) and JPEG encode and decode, per frame."""
    quality = [cv2.IMWRITE_JPEG_QUALITY, DEFAULT_QUALITY]
    render_s = encode_s = decode_s = 0.0
    size = 0
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        for k, (_, state) in enumerate(states):
            t0 = time.process_time()
            image = camera.render(state, k)
            t1 = time.process_time()
            jpeg = cv2.imencode(".jpg", image, quality)[1]
            t2 = time.process_time()
            cv2.imdecode(jpeg, cv2.IMREAD_GRAYSCALE)
            t3 = time.process_time()
            render_s, encode_s, decode_s = (
                render_s + t1 - t0,
                encode_s + t2 - t1,
                decode_s + t3 - t2,
            )
            size += len(jpeg)
        some = states[: max(len(states) // 4, 1)]
        began = time.process_time()
        for k, (_, state) in enumerate(some):
            camera.render_reference(state, k)
        reference_s = time.process_time() - began
    finally:
        cv2.setNumThreads(threads)
    n = len(states)
    return {
        "render_fps": round(n / render_s, 1),
        "reference_render_fps": round(len(some) / reference_s, 1),
        "jpeg_encode_ms": round(1000 * encode_s / n, 2),
        "jpeg_decode_ms": round(1000 * decode_s / n, 2),
        "jpeg_kB": round(size / n / 1000, 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a smoke run: few frames")
    parser.add_argument("--frames", type=int, default=None, help="frames per case (default 60)")
    parser.add_argument(
        "--goals", action="store_true", help="only the two cases of the goals (30 robots, arena)"
    )
    args = parser.parse_args()
    frames = args.frames or (6 if args.quick else 60)
    goals = {}
    for band in (False,) if args.goals else (False, True):
        for robots in (30,) if args.goals else (30, 100):
            for degraded in (False, True):
                case = run_case(robots, degraded, band, frames)
                print(json.dumps(case), flush=True)
                if robots == 30 and not band:
                    goals["degraded" if degraded else "clean"] = case
    clean, degraded = goals["clean"], goals["degraded"]
    summary = {
        "bench": "tracker_goals",
        "robots": 30,
        "pipeline_fps_clean": clean["fps"],
        "pipeline_fps_degraded": degraded["fps"],
        "apriltag3_fps_clean": clean["apriltag3_fps"],
        "apriltag3_fps_degraded": degraded["apriltag3_fps"],
        "ratio_clean": round(clean["fps"] / clean["apriltag3_fps"], 2),
        "ratio_degraded": round(degraded["fps"] / degraded["apriltag3_fps"], 2),
        "load_average": round(os.getloadavg()[0], 2),
    }
    print(json.dumps(summary), flush=True)


if __name__ == "__main__":
    main()

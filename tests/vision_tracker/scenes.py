"""Rendered test scenes with known poses, shared by the tracker's tests."""

from __future__ import annotations

import numpy as np

from sim_backend.virtual_lab.camera import (
    ArenaScene,
    CameraModel,
    Imaging,
    RobotPoses,
    VirtualCamera,
)
from vision_tracker.arena import calibrate_arena
from vision_tracker.tag_detector import DetectorConfig, TagDetector

TAG_HEIGHT_MM = ArenaScene().tag_height_mm
DEGRADED = Imaging(blur_sigma_px=1.0, noise_sigma=5.0, vignetting=0.3, light_gradient=0.2)


def grid_state(n: int, seed: int = 0, spread=(440.0, 320.0)) -> RobotPoses:
    """n robots on a jittered 10 x 10 grid clear of the corner tags, random headings, tags 0..n-1."""
    rng = np.random.default_rng(seed)
    gx, gy = np.meshgrid(
        np.linspace(-spread[0], spread[0], 10), np.linspace(-spread[1], spread[1], 10)
    )
    cells = np.column_stack([gx.ravel(), gy.ravel()])[rng.permutation(100)[:n]]
    pos = cells + rng.uniform(-15, 15, (n, 2))
    return RobotPoses(pos[:, 0], pos[:, 1], rng.uniform(-np.pi, np.pi, n), np.arange(n))


def empty_state() -> RobotPoses:
    """No robots: only the arena and its corner tags."""
    return RobotPoses(np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0, np.int64))


def calibrated(camera: VirtualCamera, use_intrinsics: bool = False):
    """The arena calibration from an empty rendered frame, as the station would make it."""
    from vision_tracker.arena import Intrinsics

    image = camera.render(empty_state())
    detections = TagDetector(DetectorConfig(corner_refinement="subpix")).detect(image)
    intrinsics = None
    if use_intrinsics:
        intrinsics = Intrinsics(
            camera_matrix=camera.camera_matrix.tolist(),
            dist_coeffs=camera.dist_coeffs.tolist(),
            image_size=(camera.camera.width_px, camera.camera.height_px),
        )
    return calibrate_arena(
        detections,
        (camera.camera.width_px, camera.camera.height_px),
        intrinsics=intrinsics,
        camera_height_mm=None if use_intrinsics else camera.camera.height_mm,
        tag_height_mm=TAG_HEIGHT_MM,
    )


def pose_errors(poses, state: RobotPoses, uid_of_tag=lambda t: t):
    """Position (mm) and heading (rad) errors of the seen robots of a pose batch vs the truth."""
    seen = poses.state == 1
    tag = np.asarray([uid_of_tag(u) for u in poses.uid[seen]], dtype=np.int64)
    row = np.searchsorted(state.tag_ids, tag)
    dx = poses.x_mm[seen] - state.x_mm[row]
    dy = poses.y_mm[seen] - state.y_mm[row]
    dth = np.angle(np.exp(1j * (poses.theta_rad[seen] - state.theta_rad[row])))
    return np.hypot(dx, dy), dth


def rms(values) -> float:
    """Root mean square."""
    return float(np.sqrt(np.mean(np.square(values))))


__all__ = ["CameraModel", "DEGRADED", "Imaging", "VirtualCamera", "calibrated", "grid_state", "rms"]

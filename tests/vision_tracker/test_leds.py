"""The camera sees the LEDs: rendered glow at kilolib's levels, read back by the tracker."""

from __future__ import annotations

import numpy as np
import pytest

from sim_backend.virtual_lab import states as s
from sim_backend.virtual_lab.camera import Imaging, RobotPoses, VirtualCamera
from sim_backend.virtual_lab.led_patterns import (
    BOOT_FLASH_S,
    IDLE_FLASH_S,
    exposed_levels,
    flash_share,
)
from sim_backend.virtual_lab.swarm import LED_BLUE, Swarm
from tests.vision_tracker.scenes import DEGRADED, calibrated, grid_state
from vision_tracker.led_reader import LedConfig, LedReader, code_levels, led_code
from vision_tracker.led_window import LedWindow
from vision_tracker.pipeline import TrackingPipeline, TrajectoryTable
from vision_tracker.roster import Roster


def colour_camera(imaging: Imaging, seed: int):
    """A colour camera and the arena calibration made from its grey twin's frame."""
    grey = VirtualCamera(imaging=imaging, seed=seed)
    camera = VirtualCamera(imaging=imaging.model_copy(update={"colour": True}), seed=seed)
    return camera, calibrated(grey)


@pytest.fixture(scope="module")
def clean():
    return colour_camera(Imaging(), 3)


def lit(state: RobotPoses, codes) -> RobotPoses:
    """The state with each robot's LED showing a kilolib code at full duty."""
    levels = code_levels(np.asarray(codes)).astype(float)
    return RobotPoses(state.x_mm, state.y_mm, state.theta_rad, state.tag_ids, led=levels)


def read(camera, calibration, state, k=0, config=None):
    image = camera.render(state, k)
    poses = np.column_stack([state.x_mm, state.y_mm, state.theta_rad])
    return LedReader(config).read(image, calibration.to_pixels, poses)


def test_every_one_of_the_64_codes_is_read_right_and_surely(clean):
    camera, calibration = clean
    state = grid_state(32, seed=5)
    for half in (np.arange(32), np.arange(32, 64)):
        reading = read(camera, calibration, lit(state, half))
        assert reading.code.tolist() == half.tolist()
        assert reading.confidence.min() > 0.8


def test_codes_at_every_level_are_read_on_degraded_frames():
    camera, calibration = colour_camera(DEGRADED, 4)
    px_per_mm = camera.camera_matrix[0, 0] / (camera.camera.height_mm - camera.scene.tag_height_mm)
    config = LedConfig(blur_mm=1.0 / px_per_mm)
    state = grid_state(64, seed=6)
    codes = np.arange(64)
    right = np.mean(
        [read(camera, calibration, lit(state, codes), k, config).code == codes for k in range(3)]
    )
    assert right >= 0.9


def test_a_glowing_neighbour_face_to_face_does_not_light_a_dark_led(clean):
    camera, calibration = clean
    # two robots touching front to front: their LEDs 4 mm apart
    state = RobotPoses(
        np.array([-16.6, 16.6, 200.0]),
        np.array([0.0, 0.0, 0.0]),
        np.array([0.0, np.pi, 0.0]),
        np.arange(3),
    )
    white, off = led_code([3, 3, 3]), 0
    reading = read(camera, calibration, lit(state, [white, off, off]))
    assert reading.code.tolist() == [white, off, off]
    reading = read(camera, calibration, lit(state, [off, led_code([0, 3, 0]), off]))
    assert reading.code.tolist() == [off, led_code([0, 3, 0]), off]
    assert reading.confidence.min() > 0.6


def test_a_1_ms_flash_is_a_thirtieth_of_a_30_ms_exposure_and_too_faint_to_read(clean):
    assert flash_share(0.0, 0.030, 0.201, IDLE_FLASH_S, 0.010) == pytest.approx(1 / 30)
    assert flash_share(0.0, 0.030, 0.201, IDLE_FLASH_S, 0.100) == 0.0
    assert flash_share(0.0, 0.030, 1.005, BOOT_FLASH_S, 0.028) == pytest.approx(2 / 30)
    swarm = Swarm(np.arange(1, 31), np.random.default_rng(0), 8.0)
    assert (swarm.state == s.IDLE).all()
    # over a whole second each robot's green is on for about 5 flashes of 1 ms
    levels = np.mean([exposed_levels(swarm, t + 0.030, 0.030) for t in np.arange(0, 1, 0.03)], 0)
    assert levels[:, 1] == pytest.approx(3 * 5 / 1005, abs=0.02)
    assert (levels[:, [0, 2]] == 0).all()
    camera, calibration = clean
    state = grid_state(30, seed=2)
    one = exposed_levels(swarm, 0.030, 0.030)
    faint = RobotPoses(state.x_mm, state.y_mm, state.theta_rad, state.tag_ids, led=one)
    reading = read(camera, calibration, faint)
    assert (reading.code == 0).all()  # at most a tenth of a level: the frame shows no colour
    flashing = one[:, 1] > 0
    assert (reading.levels[flashing, 1] > 0.05).all()
    assert (np.abs(reading.levels[~flashing, 1]) < 0.05).all()


def test_the_bootloaders_blue_blink_is_found_by_integrating_over_frames(clean):
    camera, calibration = clean
    swarm = Swarm(np.arange(1, 31), np.random.default_rng(0), 8.0)
    waiting = np.arange(30) < 15
    swarm.state[waiting] = s.BOOTLOADER
    swarm.led[waiting] = LED_BLUE
    state = grid_state(30, seed=2)
    pipeline = TrackingPipeline(calibration, Roster.from_tags(list(range(30))))
    pipeline.led_window = LedWindow(pipeline.roster.uids, frames=70)
    for k, t in enumerate(np.arange(1, 71) / 30):  # 30 frames/s, each exposed all its 33 ms
        leds = exposed_levels(swarm, t, 1 / 30)
        frame = RobotPoses(state.x_mm, state.y_mm, state.theta_rad, state.tag_ids, led=leds)
        pipeline.process_image(camera.render(frame, k), t)
    flashes = pipeline.led_window.flash_seen("blue", min_level=0.2)
    assert [uid for uid, level in flashes.items() if level > 0] == list(range(15))
    seen = pipeline.led_window.colours_seen()
    assert all(seen[uid][0].code == 0 for uid in range(30))  # mostly dark, flashes aside


def test_trajectories_carry_led_and_its_confidence(clean):
    camera, calibration = clean
    state = grid_state(10, seed=1)
    codes = np.arange(10) * 6
    pipeline = TrackingPipeline(calibration, Roster.from_tags(list(range(10))))
    table = TrajectoryTable()
    for k in range(3):
        tracked = pipeline.process_image(camera.render(lit(state, codes), k), 0.1 * k)
        table.add(tracked.poses, tracked.leds)
    frame = table.to_frame()
    assert list(frame.columns[-2:]) == ["led", "led_confidence"]
    assert (frame.groupby("uid")["led"].first().to_numpy() == codes).all()
    assert frame["led_confidence"].between(0.5, 1).all()
    grey = TrajectoryTable()
    grey.add(pipeline.process_image(camera.render(lit(state, codes), 4)[:, :, 1], 0.4).poses)
    assert "led" not in grey.to_frame().columns


def test_the_stream_carries_colour_and_the_leds_survive_the_jpeg(clean):
    from sim_backend.virtual_lab.camera import CameraFrame
    from sim_backend.virtual_lab.stream import FramePublisher, MjpegServer
    from vision_tracker.sources import MjpegStreamSource

    camera, calibration = clean
    state = grid_state(8, seed=7)
    codes = np.array([led_code(c) for c in [(3, 0, 0), (0, 3, 0), (0, 0, 3), (3, 3, 3)] * 2])
    image = camera.render(lit(state, codes), 0)
    publisher = FramePublisher()
    with MjpegServer(publisher) as server, MjpegStreamSource(server.url) as source:
        frames = iter(source)
        publisher.publish(CameraFrame(image, 1.5, 0))
        frame = next(frames)
    assert frame.colour.shape == (1080, 1920, 3) and frame.image.shape == (1080, 1920)
    poses = np.column_stack([state.x_mm, state.y_mm, state.theta_rad])
    reading = LedReader().read(frame.colour, calibration.to_pixels, poses)
    assert reading.code.tolist() == codes.tolist()


def test_leds_go_to_the_trial_trajectory_and_the_recording_in_their_colours(clean, tmp_path):
    import pyarrow.parquet as pq

    from station.backend.camera import observed
    from station.procedures.recording import log_tracked_frame, open_recording, read_entities
    from station.procedures.trials.trajectory import TrajectoryWriter

    camera, calibration = clean
    state = grid_state(4, seed=8)
    codes = np.array([led_code([3, 0, 0]), led_code([0, 2, 0]), led_code([0, 0, 1]), 0])
    pipeline = TrackingPipeline(calibration, Roster.from_tags(list(range(4))))
    tracked = pipeline.process_image(camera.render(lit(state, codes), 0), 0.0)
    writer = TrajectoryWriter(tmp_path / "trajectory.parquet")
    writer.add(0.0, observed(tracked))
    writer.close()
    table = pq.read_table(tmp_path / "trajectory.parquet").to_pandas()
    assert table["led"].tolist() == codes.tolist()
    assert table["led_confidence"].between(0.5, 1).all()
    with open_recording(tmp_path / "t.rrd", recording_id="leds") as stream:
        log_tracked_frame(stream, tracked)
    leds = read_entities(tmp_path / "t.rrd", "/arena/leds")["/arena/leds"]
    column = next(name for name in leds.column_names if "colors" in name.lower())
    packed = np.concatenate([np.asarray(v) for v in leds[column].to_pylist() if v])
    rgba = np.stack([(packed >> s) & 255 for s in (24, 16, 8)], -1)
    assert rgba.tolist() == [[255, 0, 0], [0, 170, 0], [0, 0, 85], [0, 0, 0]]

"""Emulated Kilobots in the live world: the exact flash bytes run on an ATmega328P and drive
the robot's motors and LED, and read its light sensor and battery."""

from __future__ import annotations

import time

import numpy as np
import pytest

from ohc_protocol.messages import Message, MessageType
from sim_backend.emulation.boards import Boards
from sim_backend.programs import builtin_registry
from sim_backend.virtual_lab.led_patterns import exposed_levels
from sim_backend.virtual_lab.live import LiveWorld
from sim_backend.virtual_lab.swarm import Swarm
from sim_backend.virtual_lab.true_motion import true_figures
from sim_backend.virtual_lab.truths import draw_truths
from sim_backend.world.config import WorldConfig

from .helpers import build, needs_emulation

pytestmark = needs_emulation

UIDS = [1, 2, 3]
WORLD = WorldConfig()
# Apart (no contacts), at different distances from the light's peak at the centre.
POSES = np.array([[0.0, 0.0, 0.0], [250.0, 0.0, 1.0], [0.0, -300.0, 2.0]])
GPIOR0, GPIOR1, GPIOR2, OCR0A, OCR0B = 0x3E, 0x4A, 0x4B, 0x47, 0x48


def emulated(seed: int = 3) -> LiveWorld:
    swarm = Swarm(np.array(UIDS), np.random.default_rng(seed), 8.0)
    truths = draw_truths(swarm.motor_values, seed)
    return LiveWorld(
        WORLD,
        UIDS,
        builtin_registry(),
        poses=POSES,
        truths=truths,
        seed=seed,
        swarm=swarm,
        emulate=True,
    )


def run_all(live: LiveWorld, t_s: float) -> None:
    live.receive(Message.command(MessageType.RUN).to_bytes(), np.ones(live.swarm.n, bool), t_s)


def word(boards: Boards, row: int, low: int, high: int) -> int:
    return boards.register(row, low) | boards.register(row, high) << 8


@pytest.mark.parametrize(("move", "figure"), [(1, "left_deg_s"), (2, "right_deg_s")])
def test_the_motor_registers_pivot_each_robot_as_its_truths_say(tmp_path, move, figure):
    live = emulated()
    live.install(build(tmp_path, "board_io", MOVE=move))  # the turn value from its EEPROM
    run_all(live, 0.1)
    live.advance_to(0.3)  # the program has set its motors
    start = live.poses()
    live.advance_to(1.3)
    turned = np.degrees(np.angle(np.exp(1j * (live.poses()[2] - start[2]))))
    expected = true_figures(live)[figure] * (1 if move == 1 else -1)
    assert np.all(np.abs(expected) > 5), expected  # the truths do turn them
    np.testing.assert_allclose(turned, expected, rtol=0.02, atol=0.5)


def test_straight_values_drive_at_the_true_speed(tmp_path):
    live = emulated()
    live.install(build(tmp_path, "board_io", MOVE=3))
    run_all(live, 0.1)
    live.advance_to(0.3)
    start = live.poses()
    live.advance_to(1.3)
    moved = np.hypot(live.poses()[0] - start[0], live.poses()[1] - start[1])
    np.testing.assert_allclose(moved, true_figures(live)["speed_mm_s"], rtol=0.05)


@pytest.mark.parametrize("rgb", [(3, 0, 0), (1, 2, 3), (0, 3, 1)])
def test_the_led_bits_show_the_colour_to_the_lab_and_the_camera(tmp_path, rgb):
    r, g, b = rgb
    live = emulated()
    live.install(build(tmp_path, "board_io", COLOUR=r | g << 2 | b << 4))
    run_all(live, 0.1)
    live.advance_to(0.2)
    assert live.swarm.leds().tolist() == [list(rgb)] * len(UIDS)
    # what the camera films: the levels over its exposure ending now
    filmed = exposed_levels(live.swarm, live.t_s, 0.03)
    assert filmed.tolist() == [list(map(float, rgb))] * len(UIDS)


def test_the_light_channel_reads_the_field_at_the_robot_and_6_the_battery(tmp_path):
    live = emulated()
    live.install(build(tmp_path, "board_io"))
    run_all(live, 0.1)
    live.advance_to(0.3)
    boards = live.emulated.boards
    light = [word(boards, i, GPIOR1, GPIOR2) for i in range(len(UIDS))]
    battery = [word(boards, i, OCR0A, OCR0B) for i in range(len(UIDS))]
    field = live.true_light()
    assert len(set(np.round(field))) == len(UIDS)  # the field sets them apart
    # the robot's own sensor: the field at the robot through its noisy light-sensor truth
    np.testing.assert_allclose(light, field, rtol=0.1, atol=15)
    assert np.argsort(light).tolist() == np.argsort(field).tolist()
    assert battery == live.swarm.voltage.tolist()


def test_power_down_sleep_wakes_on_the_watchdog_every_8_s_without_spinning(tmp_path):
    image = np.frombuffer(build(tmp_path, "sleeper"), np.uint8)
    boards = Boards(1)
    try:
        boards.load(np.array([0]), image[None], np.full((1, 1024), 0xFF, np.uint8), 0)
        began = time.perf_counter()
        boards.run(np.array([True]), 8_000_000 * 100)  # 100 s
        wall = time.perf_counter() - began
        assert boards.register(0, GPIOR0) == 12  # woke at 8, 16, ... 96 s
        assert boards.state(0) == "sleeping"
        assert wall < 0.05, wall  # jumped over the sleeping cycles
    finally:
        boards.close()


def test_a_paused_board_is_held_and_resumes_where_it_was(tmp_path):
    live = emulated()
    live.install(build(tmp_path, "busy"))
    run_all(live, 0.1)
    live.advance_to(0.3)
    boards = live.emulated.boards
    count = word(boards, 0, GPIOR0, GPIOR1)
    live.receive(Message.command(MessageType.WAKEUP).to_bytes(), np.ones(3, bool), 0.3)
    live.advance_to(1.0)
    assert word(boards, 0, GPIOR0, GPIOR1) == count  # nothing ran while paused
    run_all(live, 1.0)
    live.advance_to(1.2)
    assert word(boards, 0, GPIOR0, GPIOR1) != count
    assert (live.swarm.setup_runs == 1).all()  # resumed, not reset


def test_what_a_program_writes_to_eeprom_reaches_the_labs_image_and_pind0_reads_off_charger(
    tmp_path,
):
    live = emulated()
    live.install(build(tmp_path, "eeprom_writer"))
    assert (live.swarm.eeprom[:, 0x200:0x202] == 0xFF).all()
    run_all(live, 0.1)
    live.advance_to(0.3)
    assert live.swarm.eeprom[:, 0x200].tolist() == [0xA5] * len(UIDS)
    assert live.swarm.eeprom[:, 0x201].tolist() == [uid + 1 for uid in UIDS]  # read its uid
    boards = live.emulated.boards
    assert [boards.register(row, GPIOR0) for row in range(len(UIDS))] == [1] * len(UIDS)

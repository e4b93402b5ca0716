"""Programs written for Kilombo (our own, in its style) build unchanged for the robot and run
in our world: user data (REGISTER_USERDATA / mydata), messages, and the callbacks botinfo,
json_state, lighting and obstacles."""

from __future__ import annotations

import subprocess

import numpy as np

from sim_backend.native import NativeController
from sim_backend.world.config import CommsConfig, WorldConfig
from sim_backend.world.world import World
from tests.firmware.helpers import EM_AVR, FIRMWARE, elf_machine, needs_avr
from tests.sim_backend.native.helpers import program

LINE = np.array([[50.0 * i - 100.0, 0.0, 0.0] for i in range(5)])  # 50 mm apart


def gradient_world() -> tuple[World, NativeController]:
    config = WorldConfig(robots=5, seed=2, comms=CommsConfig(distance_noise_mm=0, msg_success=1))
    world = World(config, runs=2, poses=LINE)
    controller = NativeController(program("kilombo_gradient.c"))
    world.attach(controller)
    return world, controller


def test_user_data_and_messages_make_a_hop_count_gradient():
    world, controller = gradient_world()
    world.run(200)
    for run in range(2):
        states = [controller.json_state(run, i) for i in range(5)]
        assert [s["gradient"] for s in states] == [0, 1, 2, 3, 4]
        assert all(s["heard"] > 0 for s in states)
        assert controller.botinfo(run, 3) == "uid 3 gradient 3"


def test_the_lighting_callback_is_get_ambientlight_at_the_robot():
    world, controller = gradient_world()
    world.run(3)
    lights = [controller.json_state(0, i)["light"] for i in range(5)]
    assert lights == [int(x) for x in world.x[0]]


def test_an_obstacles_callback_holds_robots_back():
    world = World(
        WorldConfig(robots=3, seed=4), runs=1, poses=[[0, -100, 0], [0, 0, 0], [0, 100, 0]]
    )
    world.attach(NativeController(program("kilombo_fence.c")))
    world.run(600)  # 7 mm/s for 19 s would reach x = 135
    assert (world.x <= 100.0 + 1e-9).all()
    assert (world.x > 90.0).all(), "they drove up to the fence"


def test_a_program_without_callbacks_answers_none():
    world = World(WorldConfig(robots=2, seed=4), runs=1)
    controller = NativeController(program("kilombo_fence.c"))
    world.attach(controller)
    assert controller.botinfo(0, 0) is None and controller.json_state(0, 1) is None


@needs_avr
def test_kilombo_programs_build_for_the_robot_unchanged(tmp_path):
    for name in ("kilombo_gradient.c", "kilombo_fence.c"):
        obj = tmp_path / f"{name}.o"
        subprocess.run(
            ["avr-gcc", "-mmcu=atmega328p", "-Os", "-std=gnu99", "-DF_CPU=8000000UL"]
            + ["-I", str(FIRMWARE / "include"), "-c", str(program(name)), "-o", str(obj)],
            check=True,
        )
        assert elf_machine(obj) == EM_AVR

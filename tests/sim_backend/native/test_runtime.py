"""The host kilolib runtime: per-robot globals, time, randomness, messages, EEPROM, printf,
exit(), and the build (errors and cache), with small C programs of our own."""

from __future__ import annotations

import os
import re
import shutil

import numba
import numpy as np
import pytest

from sim_backend.native import NativeBuildError, NativeController, build_library
from sim_backend.world.config import CommsConfig, WorldConfig
from sim_backend.world.errors import WorldRunError
from sim_backend.world.world import World
from tests.sim_backend.native.helpers import program, robots, sensing


def lines_by_robot(controller: NativeController) -> dict[tuple[int, int], list[str]]:
    """Debug output grouped by (run, robot), each text split into lines."""
    out: dict[tuple[int, int], list[str]] = {}
    for line in controller.debug_output():
        out.setdefault((line.run, line.robot), []).extend(line.text.splitlines())
    return out


def test_each_robot_has_its_own_globals_and_statics():
    world = World(WorldConfig(robots=4, seed=1), runs=2)
    controller = NativeController(program("globals.c"))
    world.attach(controller)
    world.run(21)
    out = lines_by_robot(controller)
    assert sorted(out) == [(r, i) for r in range(2) for i in range(4)]
    for (_, i), lines in out.items():
        assert lines == [f"uid {i} counter {21 * (i + 1)} calls 21 total 26"]


def test_delay_moves_time_on_in_whole_ticks():
    world = World(WorldConfig(robots=2, seed=1), runs=1)
    controller = NativeController(program("timing.c"))
    world.attach(controller)
    world.run(12)
    assert lines_by_robot(controller)[(0, 0)] == [
        "loop 0", "after 3", "loop 4", "after 7", "loop 8", "after 11"
    ]  # fmt: skip
    turn_left = world.calibration[0, :, 0]
    np.testing.assert_array_equal(world.motors[0, :, 0], turn_left)  # the spin-up is over
    np.testing.assert_array_equal(world.motors[0, :, 1], 0)


def random_bytes(world: World) -> dict[tuple[int, int], tuple[list[int], list[int]]]:
    controller = NativeController(program("random.c"))
    world.attach(controller)
    world.run(1)
    found = {}
    for (r, i), (line,) in lines_by_robot(controller).items():
        numbers = [int(v) for v in re.findall(r"\d+", line)]
        found[(r, i)] = (numbers[:3], numbers[3:])
    return found


def test_rand_soft_is_shared_within_a_run_and_rand_hard_is_per_robot():
    config = WorldConfig(robots=4, seed=7)
    got = random_bytes(World(config, runs=3))
    for r in range(3):
        softs = {tuple(got[(r, i)][0]) for i in range(4)}
        hards = {tuple(got[(r, i)][1]) for i in range(4)}
        assert len(softs) == 1, "the robots of a run share rand_soft's seed"
        assert len(hards) == 4, "rand_hard is each robot's own"
    assert len({tuple(got[(r, 0)][0]) for r in range(3)}) == 3, "runs differ"
    again = random_bytes(World(config, runs=3))
    assert again == got
    third = random_bytes(World(config, runs=1, first_run=2))
    assert all(third[(0, i)] == got[(2, i)] for i in range(4))


def chat_world(bad_crc: bool = False) -> tuple[World, NativeController]:
    config = WorldConfig(robots=2, seed=3, comms=CommsConfig(distance_noise_mm=0, msg_success=1))
    world = World(config, runs=1, poses=np.array([[0.0, 0.0, 0.0], [50.0, 0.0, 0.0]]))
    controller = NativeController(program("chat.c"), {"BAD_CRC": int(bad_crc)})
    world.attach(controller)
    return world, controller


def test_messages_go_out_at_each_robots_slot_and_arrive_with_their_distance():
    world, controller = chat_world()
    world.run(50)
    out = lines_by_robot(controller)
    period = world.rules.period_ticks
    for i in range(2):
        phase = int(world.phase[0, i])
        slots = [t for t in range(1, 50) if (t - phase) % period == 0]
        assert [line for line in out[(0, i)] if line.startswith("sent")] == [
            f"sent {k + 1} at {t}" for k, t in enumerate(slots)
        ]
        heard = [line for line in out[(0, 1 - i)] if line.startswith("heard")]
        assert heard == [f"heard {i} type 7 crc 1 at 50 mm"] * len(slots)


def test_a_c_program_keeps_kilombos_message_slots_and_refuses_its_timed_steps():
    """Kilombo's rules reach C programs through the shared kernels (15-tick slots here); its
    several loops per kilo_tick do not, and attaching a C program to them is refused."""
    comms = CommsConfig(distance_noise_mm=0, msg_success=1)
    config = WorldConfig(robots=2, seed=3, rules="kilombo", time_step_s="tick", comms=comms)
    poses = np.array([[0.0, 0.0, 0.0], [50.0, 0.0, 0.0]])
    world = World(config, runs=1, poses=poses)
    controller = NativeController(program("chat.c"), {"BAD_CRC": 0})
    world.attach(controller)
    world.run(50)
    out = lines_by_robot(controller)
    assert world.rules.period_ticks == 15
    for i in range(2):
        phase = int(world.phase[0, i])
        slots = [t for t in range(1, 50) if (t - phase) % 15 == 0]
        assert [line for line in out[(0, i)] if line.startswith("sent")] == [
            f"sent {k + 1} at {t}" for k, t in enumerate(slots)
        ]
        assert len([line for line in out[(0, 1 - i)] if line.startswith("heard")]) == len(slots)
    timed = World(config.model_copy(update={"time_step_s": None}), runs=1, poses=poses)
    with pytest.raises(WorldRunError, match="time_step_s = 0.02"):
        timed.attach(NativeController(program("chat.c"), {"BAD_CRC": 0}))


def test_a_message_with_a_bad_crc_is_never_sent_or_heard():
    world, controller = chat_world(bad_crc=True)
    world.run(50)
    assert controller.debug_output() == []


def test_exit_halts_the_robots_program_and_the_world_goes_on():
    world = World(WorldConfig(robots=3, seed=1), runs=1)
    controller = NativeController(program("halting.c"))
    world.attach(controller)
    x0 = world.x.copy()
    world.run(30)
    assert lines_by_robot(controller)[(0, 1)] == [f"tick {t}" for t in range(6)]
    assert (world.x != x0).any(), "its motors run on as it left them"


def test_one_library_copy_per_worker_thread():
    world = World(WorldConfig(robots=3, seed=1), runs=4)
    controller = NativeController(program("globals.c"))
    world.attach(controller)
    copies = min(4, numba.get_num_threads())
    assert len({lib.path for lib in controller.libraries}) == copies
    assert sorted(set(controller.copy_of_run)) == list(range(copies))


def test_stepping_without_a_world_uses_the_given_sensing():
    controller = NativeController(program("chat.c"))
    controller.reset(robots([4, 9]))
    heard = {(0, 0): [(bytes([9, 0]), 7, 61)], (0, 1): [(bytes([4, 0]), 3, 200)]}
    action = controller.step(0, sensing([[100, 100]], heard))
    assert action.transmit.all(), "without transmit slots a robot offers every tick"
    assert [line.text for line in controller.debug_output()] == [
        "heard 9 type 7 crc 1 at 61 mm\n",
        "heard 4 type 3 crc 1 at 200 mm\n",
    ]


def test_a_program_that_does_not_compile_is_one_error_with_the_compilers_words():
    with pytest.raises(NativeBuildError, match=r"broken\.c: does not compile for the host") as e:
        build_library(program("broken.c"))
    assert "error" in str(e.value)


def test_a_program_without_main_is_named():
    with pytest.raises(NativeBuildError, match=r"no_main\.c: the program has no main\(\)"):
        build_library(program("no_main.c"))


def test_a_missing_compiler_is_one_clear_error(monkeypatch):
    monkeypatch.setenv("CC", "no-such-compiler-here")
    with pytest.raises(NativeBuildError, match="no C compiler found .*install gcc or set CC"):
        build_library(program("globals.c"))


def test_bad_sources_and_options_are_named(tmp_path):
    with pytest.raises(NativeBuildError, match="no C program at"):
        build_library(tmp_path / "missing.c")
    with pytest.raises(NativeBuildError, match="'1X' is not a C identifier"):
        build_library(program("chat.c"), {"1X": 1})
    with pytest.raises(NativeBuildError, match="give a number or a C identifier"):
        build_library(program("chat.c"), {"BAD_CRC": "1; evil"})


def test_libraries_are_cached_and_rebuilt_when_the_source_or_options_change(tmp_path):
    source = tmp_path / "mine.c"
    shutil.copy(program("globals.c"), source)
    first = build_library(source)
    stamp = os.stat(first).st_mtime_ns
    assert build_library(source) == first and os.stat(first).st_mtime_ns == stamp
    assert build_library(source, {"UNUSED_OPTION": 1}) != first
    source.write_text(source.read_text().replace("counter += kilo_uid + 1", "counter += 2"))
    assert build_library(source) != first

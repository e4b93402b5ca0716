"""The placement program: its C source (run on the host) and the virtual lab's vectorised
Python controller agree tick for tick on a sequence of moves, as the OHC repeats them."""

from __future__ import annotations

import numpy as np

from ohc_protocol.messages import Message
from ohc_protocol.placement_program import PLACEMENT_TYPE, Move, PlacementMove, stop_every_robot
from sim_backend.controllers.interface import Robots
from sim_backend.controllers.placement import PlacementProgram
from sim_backend.native import NativeController
from sim_backend.native.thesis import rgb
from sim_backend.programs import builtin_registry
from sim_backend.programs.builds import FIRMWARE
from tests.sim_backend.native.helpers import sensing

UIDS = [3, 4, 5]
CALIBRATION = [(70, 71, 65, 66), (80, 60, 72, 69), (55, 58, 61, 63)]
WAITING, MOVING = rgb(1, 0, 1), rgb(0, 2, 2)


def robots() -> Robots:
    uid = np.array([UIDS], np.int32)
    calibration = np.array([CALIBRATION], np.uint8)
    return Robots(uid=uid, calibration=calibration, rngs=(np.random.default_rng(0),))


def schedule() -> list[tuple[Message | None, tuple[int, ...]]]:
    """Per tick: the message the OHC repeats (or none) and which robots hear it."""
    everyone = (0, 1, 2)
    forged_broadcast = Message(bytes([0xFF, 0xFF, 9, Move.FORWARD, 20, 0, 0, 0, 0]), PLACEMENT_TYPE)
    zero_ticks = Message(bytes([5, 0, 3, Move.LEFT, 0, 0, 0, 0, 0]), PLACEMENT_TYPE)
    unknown = Message(bytes([4, 0, 8, 9, 30, 0, 0, 0, 0]), PLACEMENT_TYPE)
    steps: list[tuple[Message | None, tuple[int, ...]]] = []

    def repeat(message, ticks, to=everyone):
        steps.extend([(message, to)] * ticks)

    repeat(PlacementMove(3, 1, Move.LEFT, 12).to_message(), 4)
    repeat(PlacementMove(4, 1, Move.FORWARD, 30).to_message(), 3)
    repeat(PlacementMove(3, 1, Move.LEFT, 12).to_message(), 10)  # a repeat: not restarted
    repeat(None, 3)
    repeat(PlacementMove(5, 7, Move.RIGHT, 6).to_message(), 2, to=(2,))
    repeat(PlacementMove(3, 2, Move.FORWARD, 40).to_message(), 3, to=(0, 1))
    repeat(None, 5)
    repeat(stop_every_robot(3).to_message(), 2)  # ends uid 3's drive early
    repeat(forged_broadcast, 3)  # a move to every robot stops them (none starts)
    repeat(PlacementMove(5, 8, Move.LEFT, 9).to_message(), 2)
    repeat(zero_ticks, 2)
    repeat(PlacementMove(4, 2, Move.RIGHT, 50).to_message(), 2)
    repeat(unknown, 2)  # an unknown move stops uid 4
    repeat(PlacementMove(3, 4, Move.RIGHT, 5).to_message(), 1)
    repeat(None, 30)
    return steps


def test_the_c_program_and_the_python_controller_agree_tick_for_tick():
    c_program, python = NativeController(FIRMWARE / "placement.c"), PlacementProgram()
    c_program.reset(robots())
    python.reset(robots())
    c_motors, py_motors, c_moving, py_moving = [], [], [], []
    for tick, (message, to) in enumerate(schedule()):
        inbox = (
            None if message is None else {(0, i): [(message.data, message.type, 50)] for i in to}
        )
        c_action = c_program.step(tick, sensing([[0, 0, 0]], inbox))
        py_action = python.step(tick, sensing([[0, 0, 0]], inbox))
        assert set(c_action.state[0].tolist()) <= {WAITING, MOVING}, f"tick {tick}: LED"
        c_motors.append(c_action.motors[0].copy())
        py_motors.append(py_action.motors[0].copy())
        c_moving.append(c_action.state[0] == MOVING)
        py_moving.append(py_action.state[0] == 1)
    c_motors, py_motors = np.array(c_motors), np.array(py_motors)
    assert np.array_equal(c_motors, py_motors)
    assert np.array_equal(np.array(c_moving), np.array(py_moving))
    # What the sequence means, so that agreeing on nothing cannot pass:
    assert tuple(c_motors[0, 0]) == (70, 0) and tuple(c_motors[11, 0]) == (70, 0)
    assert tuple(c_motors[12, 0]) == (0, 0), "twelve ticks of a left turn, repeats ignored"
    assert tuple(c_motors[4, 1]) == (72, 69) and tuple(c_motors[33, 1]) == (0, 0)
    assert tuple(c_motors[20, 2]) == (0, 58) and tuple(c_motors[26, 2]) == (0, 0)
    moving_ticks = np.array(c_moving).sum(axis=0)
    # uid 3: its left turn, its drive until the stop, its last turn; uid 4: its drive until
    # the stop, its turn until the unknown move; uid 5: its turn, its turn until zero ticks.
    assert moving_ticks.tolist() == [12 + 8 + 5, 26 + 2, 6 + 2]


def test_the_registered_placement_program_runs_the_python_controller():
    bundle = builtin_registry().get("placement")
    assert isinstance(bundle.make_controller(), PlacementProgram)
    assert bundle.c_source == FIRMWARE / "placement.c"

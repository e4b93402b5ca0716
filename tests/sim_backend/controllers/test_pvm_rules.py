"""Every rule of the spec's four controllers, on scripted readings and messages."""

import numpy as np
import pytest

from sim_backend.controllers.pvm import (
    COLLISION_WAIT,
    SEARCH_FORWARD,
    SEARCH_TURN,
    SUCCEEDED,
    TURN_AROUND,
)
from tests.sim_backend.controllers.helpers import CAL, drive, make_controller, message

FORWARD = (CAL[2], CAL[3])
LEFT = (CAL[0], 0)
RIGHT = (0, CAL[1])
STOP = (0, 0)


def motors(trace):
    return [m for m, _, _ in trace]


# --- PVM -------------------------------------------------------------------------------


def test_pvm_better_goes_forward_for_a_step():
    trace = drive(make_controller("pvm"), [500] * 10)
    assert motors(trace) == [FORWARD] * 10  # 500 < 1023: BETTER at the tick-0 decision


def test_pvm_none_turns():
    trace = drive(make_controller("pvm"), [500] * 11)
    assert trace[10][0] == LEFT  # tick 10: the same reading -> NONE -> turn
    assert trace[10][2] == SEARCH_TURN


def test_pvm_worse_turns():
    trace = drive(make_controller("pvm", turn="right"), [500] * 10 + [510])
    assert trace[10][0] == RIGHT


def test_pvm_same_reading_for_300_ticks_stops():
    trace = drive(make_controller("pvm", success_ticks=300), [500] * 301)
    assert trace[298][0] != STOP
    assert trace[299][0] == STOP and trace[299][2] == SUCCEEDED  # the 300th tick at 500
    assert trace[299][1][5] == 1


def test_pvm_success_is_lost_when_the_reading_changes():
    controller = make_controller("pvm", success_ticks=30)
    trace = drive(controller, [500] * 40 + [490])
    assert trace[39][2] == SUCCEEDED
    assert trace[40][0] == FORWARD and trace[40][2] == SEARCH_FORWARD  # BETTER, decides at once
    assert not controller.success()[0][0, 0]


# --- CPVM ------------------------------------------------------------------------------


def test_cpvm_three_none_steps_forward_then_a_turn():
    trace = drive(make_controller("cpvm"), [500] * 51)
    # decisions at 0 (BETTER), 10, 20, 30 (NONE x3 -> forward), 40 (4th NONE -> turn), 50 forward
    assert [trace[t][0] for t in (0, 10, 20, 30, 40, 50)] == [FORWARD] * 4 + [LEFT, FORWARD]


def test_cpvm_worse_turns_around_for_256_ticks():
    trace = drive(make_controller("cpvm"), [500] * 10 + [520] * 300)
    turning = motors(trace)[10 : 10 + 256]
    assert turning == [LEFT] * 256
    assert trace[10][2] == TURN_AROUND
    assert trace[10 + 256][0] == FORWARD  # the turn-around is over: NONE after WORSE -> forward


def test_cpvm_worse_after_a_turn_reverses_the_turn_direction():
    readings = [500] * 41 + [500] * 9 + [530] * 20  # turn at 40 (4th NONE), WORSE at 50
    trace = drive(make_controller("cpvm", turn="left"), readings)
    assert trace[40][0] == LEFT
    assert trace[50][0] == RIGHT and trace[50][2] == TURN_AROUND


def test_cpvm_worse_after_worse_keeps_the_direction():
    controller = make_controller("cpvm", turn="left", turn_around_ticks=10)
    readings = [500] * 10 + [520] * 10 + [540] * 10
    trace = drive(controller, readings)
    # 10: WORSE after FORWARD -> no reversal, LEFT; 20: WORSE after WORSE -> still LEFT
    assert trace[10][0] == LEFT and trace[20][0] == LEFT


def test_cpvm_success_at_personal_best_stops_for_good():
    controller = make_controller("cpvm", success_ticks=300)
    trace = drive(controller, [400] * 5 + [450] * 5 + [400] * 300 + [100] * 5)
    # personal best 400 reached at tick 0, left at 5, back at 10: 300 consecutive ticks end at 309
    assert trace[308][2] != SUCCEEDED and trace[309][2] == SUCCEEDED
    later = trace[310:]
    assert all(m == STOP and s == SUCCEEDED for m, _, s in later)
    assert all(msg[0] + 256 * msg[1] == 400 for _, msg, _ in later)  # no longer updates readings
    success, tick = controller.success()
    assert success[0, 0] and tick[0, 0] == 309


def test_cpvm_a_reading_off_the_best_restarts_the_count():
    trace = drive(make_controller("cpvm", success_ticks=50), [400] * 49 + [401] + [400] * 49)
    assert all(s != SUCCEEDED for _, _, s in trace)


# --- S-CPVM ----------------------------------------------------------------------------


def test_scpvm_message_layout():
    trace = drive(make_controller("s-cpvm", uid=0x0102), [0x0305])
    assert trace[0][1] == [0x05, 0x03, 0x02, 0x01, 0, 0, 0, 0, 0]


def test_scpvm_nbest_comes_from_neighbours():
    controller = make_controller("s-cpvm", success_ticks=20)
    msgs = {0: [(message(100, 9), 0, 60)]}
    trace = drive(controller, [300] * 40, msgs)
    assert controller.field("nbest")[0, 0] == 100
    assert all(s != SUCCEEDED for _, _, s in trace)  # own reading never equals nBest


def test_scpvm_success_at_nbest_for_300_ticks():
    trace = drive(make_controller("s-cpvm", success_ticks=300), [250] * 300)
    assert trace[298][2] != SUCCEEDED and trace[299][2] == SUCCEEDED


def test_scpvm_joins_a_successful_neighbour_within_40_mm():
    msgs = {5: [(message(50, 9, success=1), 0, 39)]}
    trace = drive(make_controller("s-cpvm"), [300] * 8, msgs)
    assert trace[4][2] != SUCCEEDED and trace[5][2] == SUCCEEDED and trace[5][1][5] == 1


def test_scpvm_does_not_join_at_40_mm_or_more():
    msgs = {5: [(message(50, 9, success=1), 0, 40)]}
    trace = drive(make_controller("s-cpvm"), [300] * 8, msgs)
    assert all(s != SUCCEEDED for _, _, s in trace)


def test_messages_of_another_type_are_ignored():
    controller = make_controller("s-cpvm")
    drive(controller, [300] * 3, {1: [(message(10, 9, success=1), 0x85, 35)]})
    assert controller.field("nbest")[0, 0] == 300 and not controller.success()[0][0, 0]


# --- CS-CPVM ---------------------------------------------------------------------------


def test_cscpvm_accumulates_time_at_nbest_after_the_start_tick():
    visits = ([200] * 100 + [210] * 50) * 3
    cs = drive(make_controller("cs-cpvm", success_ticks=300, cumulative_from_tick=0), visits)
    s = drive(make_controller("s-cpvm", success_ticks=300), visits)
    assert all(state != SUCCEEDED for _, _, state in s)
    first = next(t for t, (_, _, state) in enumerate(cs) if state == SUCCEEDED)
    assert first == 399  # 100 + 100 + 100 ticks at nBest: the 300th is tick 399


def test_cscpvm_before_the_start_tick_counts_consecutively():
    visits = ([200] * 100 + [210] * 50) * 3
    cs = drive(make_controller("cs-cpvm", success_ticks=300, cumulative_from_tick=3500), visits)
    assert all(state != SUCCEEDED for _, _, state in cs)


def test_cscpvm_total_restarts_when_nbest_changes():
    readings = [200] * 250 + [210] * 10 + [200] * 100
    msgs = {255: [(message(150, 9), 0, 60)]}
    trace = drive(
        make_controller("cs-cpvm", success_ticks=300, cumulative_from_tick=0), readings, msgs
    )
    assert all(state != SUCCEEDED for _, _, state in trace)


# --- shared: collisions, transmitters, classification ----------------------------------


@pytest.mark.parametrize("algorithm", ["pvm", "cpvm", "s-cpvm", "cs-cpvm"])
def test_collision_higher_uid_stops_for_that_tick(algorithm):
    msgs = {3: [(message(900, 2), 0, 35)]}
    trace = drive(make_controller(algorithm, uid=5), [500] * 6, msgs)
    assert trace[3][0] == STOP and trace[3][2] == COLLISION_WAIT and trace[3][1][4] == 1
    assert trace[4][0] == FORWARD  # only for that tick


@pytest.mark.parametrize("algorithm", ["pvm", "cpvm", "s-cpvm", "cs-cpvm"])
def test_collision_lower_uid_carries_on_forward(algorithm):
    readings = [500] * 10 + [500] * 3  # tick 10 decides to turn (PVM) / forward (CPVM)
    msgs = {10: [(message(900, 9), 0, 35)], 11: [(message(900, 9), 0, 35)]}
    trace = drive(make_controller(algorithm, uid=5), readings, msgs)
    assert trace[10][0] == FORWARD and trace[11][0] == FORWARD


def test_no_collision_at_40_mm():
    trace = drive(make_controller("cpvm", uid=5), [500] * 4, {2: [(message(900, 2), 0, 40)]})
    assert trace[2][0] == FORWARD


def test_uid0_only_transmits_with_the_published_code_option():
    for uid, expected in ((0, True), (3, False)):
        controller = make_controller("s-cpvm", uid=uid, transmitters="uid0")
        from tests.sim_backend.controllers.helpers import sensing

        action = controller.step(0, sensing(400))
        assert bool(action.transmit[0, 0]) is expected
    controller = make_controller("s-cpvm", uid=3)
    assert bool(controller.step(0, sensing(400)).transmit[0, 0])


def test_step_classification_compares_with_the_previous_decision():
    # readings drift down then flat: per tick the decision tick sees NONE, per step BETTER
    readings = [500 - t // 3 for t in range(11)]
    readings[10] = readings[9]
    tick_trace = drive(make_controller("pvm", classify="tick"), readings)
    step_trace = drive(make_controller("pvm", classify="step"), readings)
    assert tick_trace[10][0] == LEFT
    assert step_trace[10][0] == FORWARD


def test_initial_turn_direction_is_shared_by_all_robots_of_a_run():
    from sim_backend.controllers.interface import Robots
    from sim_backend.controllers.pvm import F_TURN_DIR, PVMConfig, PVMController

    controller = PVMController(PVMConfig(algorithm="cpvm"))
    rngs = tuple(np.random.default_rng(s) for s in range(8))
    controller.reset(
        Robots(
            uid=np.tile(np.arange(6, dtype=np.int32), (8, 1)),
            calibration=np.full((8, 6, 4), 70, np.uint8),
            rngs=rngs,
        )
    )
    turn = controller.cstate[..., F_TURN_DIR]
    assert (turn == turn[:, :1]).all()
    assert len(np.unique(turn[:, 0])) == 2  # both directions occur across runs

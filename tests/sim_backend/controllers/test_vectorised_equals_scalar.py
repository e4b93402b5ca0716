"""Gymnasium-style: the vectorised controller equals the scalar reference robot by robot."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_backend.controllers.interface import Robots, Sensing
from sim_backend.controllers.pvm import F_TURN_DIR, LEFT, STATE_NAMES, PVMConfig, PVMController
from tests.sim_backend.controllers.pvm_reference import ReferenceRobot

RUNS, ROBOTS, K = 3, 4, 3
OPTIONS = dict(success_ticks=25, turn_around_ticks=17, cumulative_from_tick=150)


def scripted_inputs(rng: np.random.Generator, ticks: int):
    """Light readings that wander with plateaus, and random neighbour messages."""
    steps = rng.choice([-2, -1, 1, 2], size=(ticks, RUNS, ROBOTS)) * (
        rng.random((ticks, RUNS, ROBOTS)) < 0.12
    )
    light = np.clip(300 + np.cumsum(steps, axis=0), 0, 1023).astype(np.int16)
    count = (rng.random((ticks, RUNS, ROBOTS)) < 0.25) * rng.integers(
        1, K + 1, (ticks, RUNS, ROBOTS)
    )
    data = np.zeros((ticks, RUNS, ROBOTS, K, 9), np.uint8)
    reading = light[..., None] + rng.integers(-4, 60, (ticks, RUNS, ROBOTS, K))
    uid = rng.integers(0, 8, (ticks, RUNS, ROBOTS, K))
    data[..., 0], data[..., 1] = reading & 255, reading >> 8
    data[..., 2], data[..., 3] = uid & 255, uid >> 8
    data[..., 5] = rng.random((ticks, RUNS, ROBOTS, K)) < 0.002
    types = np.where(rng.random((ticks, RUNS, ROBOTS, K)) < 0.9, 0, 0x85).astype(np.uint8)
    dist = rng.integers(33, 71, (ticks, RUNS, ROBOTS, K)).astype(np.int16)
    return light, count.astype(np.int16), data, types, dist


def compare(algorithm: str, classify: str, seed: int, ticks: int) -> None:
    rng = np.random.default_rng(seed)
    uids = np.tile(np.array([0, 3, 5, 7], np.int32), (RUNS, 1))
    calibration = rng.integers(60, 80, (RUNS, ROBOTS, 4)).astype(np.uint8)
    controller = PVMController(PVMConfig(algorithm=algorithm, classify=classify, **OPTIONS))
    controller.reset(
        Robots(
            uid=uids,
            calibration=calibration,
            rngs=tuple(np.random.default_rng(seed + r) for r in range(RUNS)),
        )
    )
    turns = controller.cstate[..., F_TURN_DIR]
    robots = [
        [
            ReferenceRobot(
                algorithm,
                int(uids[r, i]),
                tuple(int(v) for v in calibration[r, i]),
                "left" if turns[r, i] == LEFT else "right",
                classify=classify,
                step_ticks=10,
                turn_around_ticks=17,
                success_ticks=25,
                cumulative_from=150,
            )  # fmt: skip
            for i in range(ROBOTS)
        ]
        for r in range(RUNS)
    ]
    light, count, data, types, dist = scripted_inputs(rng, ticks)
    for t in range(ticks):
        action = controller.step(t, Sensing(light[t], count[t], data[t], types[t], dist[t]))
        for r in range(RUNS):
            for i in range(ROBOTS):
                inbox = [
                    (
                        [int(b) for b in data[t, r, i, k]],
                        int(types[t, r, i, k]),
                        int(dist[t, r, i, k]),
                    )
                    for k in range(count[t, r, i])
                ]
                motors, msg, state = robots[r][i].tick(t, int(light[t, r, i]), inbox)
                where = f"{algorithm}/{classify} tick {t} run {r} robot {i}"
                assert tuple(action.motors[r, i]) == motors, where
                assert [int(b) for b in action.message[r, i]] == msg, where
                assert STATE_NAMES[action.state[r, i]] == state, where
    success, tick = controller.success()
    for r in range(RUNS):
        for i in range(ROBOTS):
            assert (
                success[r, i] == robots[r][i].succeeded and tick[r, i] == robots[r][i].success_tick
            )


@pytest.mark.parametrize("classify", ["tick", "step"])
@pytest.mark.parametrize("algorithm", ["pvm", "cpvm", "s-cpvm", "cs-cpvm"])
def test_vectorised_controller_equals_the_scalar_reference(algorithm, classify):
    compare(algorithm, classify, seed=11, ticks=400)


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 2**31), algorithm=st.sampled_from(["pvm", "cpvm", "s-cpvm", "cs-cpvm"]))
def test_vectorised_equals_scalar_for_any_script(seed, algorithm):
    compare(algorithm, "tick", seed=seed, ticks=200)

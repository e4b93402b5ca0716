"""Gymnasium-style conformance: the thesis controllers and RW-PVM in C (native runtime) equal
the vectorised Python controllers tick for tick, in the world and on scripted inputs (RW-PVM's
roulette draws from rand_hard() on both sides, seeded alike, so it is compared as it is).

One difference is inherent: with ``initial_turn="random"`` the Python controller draws one
direction per run from the run's generator, the C program draws it with rand_soft() (the same
on every robot of a run, whose robots share the soft seed). Both choose one direction per run,
but not the same one, so the comparisons fix the direction, and a separate test checks that
the C program's random choice is shared within a run and varies between runs.
"""

from __future__ import annotations

import numpy as np
import pytest

from sim_backend.controllers.interface import Controller, Sensing
from sim_backend.controllers.pvm import PVMConfig, PVMController
from sim_backend.native.thesis import native_pvm_controller
from sim_backend.world.world import World
from tests.sim_backend.controllers.test_vectorised_equals_scalar import (
    ROBOTS,
    RUNS,
    scripted_inputs,
)
from tests.sim_backend.native.helpers import noisy_world, robots

# Short rules so that successes, cumulative success and turn-arounds all happen in a short run.
SHORT = dict(success_ticks=60, cumulative_from_tick=200, turn_around_ticks=64)
CASES = [
    dict(algorithm=a, initial_turn=t, classify=c)
    for a in ("pvm", "cpvm", "s-cpvm", "cs-cpvm", "rw-pvm")
    for t, c in (("left", "tick"), ("right", "step"))
] + [dict(algorithm="s-cpvm", initial_turn="left", transmitters="uid0")]
# RW-PVM's wheel draws from rand_hard() on both sides; weights that make every factor common.
RW_WEIGHTS = dict(w_momentum=1.0, w_cognitive=1.0, w_social=2.0)


def twin_worlds(options, runs=3, robots_=20, seed=5):
    """The same world twice: one run by the Python controller, one by the C program."""
    config = noisy_world(robots_, seed)
    python_world, c_world = World(config, runs=runs), World(config, runs=runs)
    python = PVMController(PVMConfig(**options))
    native = native_pvm_controller(**options)
    python_world.attach(python)
    c_world.attach(native)
    return python_world, python, c_world, native


def assert_same(a: World, b: World) -> None:
    # Messages are compared as delivered: a C robot offers its message only before its slot.
    for name in (
        "x",
        "y",
        "th",
        "light",
        "disp",
        "motors",
        "inbox_count",
        "inbox_data",
        "inbox_dist",
    ):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


@pytest.mark.parametrize("options", CASES, ids=lambda o: "-".join(o.values()))
def test_the_c_controller_moves_like_the_vectorised_one(options):
    if options["algorithm"] == "rw-pvm":
        options = {**options, **RW_WEIGHTS}
    python_world, python, c_world, native = twin_worlds({**options, **SHORT})
    for _ in range(300):  # tick for tick
        python_world.run(1)
        c_world.run(1)
        assert_same(python_world, c_world)
    for _ in range(6):  # then in compiled stretches
        python_world.run(400)
        c_world.run(400)
        assert_same(python_world, c_world)
    declared, when = python.success()
    native_declared, native_when = native.success()
    np.testing.assert_array_equal(declared, native_declared)
    np.testing.assert_array_equal(when, native_when)
    if options["algorithm"] != "pvm":
        assert declared.any(), "the case should reach successes"
    if options["algorithm"] == "rw-pvm":
        assert (python.field("chosen_social") > 0).sum() >= 10, "social steps should be taken"


@pytest.mark.slow
def test_cs_cpvm_in_c_equals_the_vectorised_one_on_the_thesis_run():
    options = dict(algorithm="cs-cpvm", initial_turn="left")
    python_world, python, c_world, native = twin_worlds(options, runs=2, robots_=30, seed=11)
    for _ in range(31):
        python_world.run(500)
        c_world.run(500)
        assert_same(python_world, c_world)
    np.testing.assert_array_equal(python.success()[1], native.success()[1])


@pytest.mark.parametrize("algorithm", ["pvm", "cpvm", "s-cpvm", "cs-cpvm", "rw-pvm"])
@pytest.mark.parametrize("classify", ["tick", "step"])
def test_the_c_controller_answers_scripted_inputs_like_the_vectorised_one(algorithm, classify):
    options = dict(algorithm=algorithm, classify=classify, initial_turn="right", **SHORT)
    light, count, data, types, dist = scripted_inputs(np.random.default_rng(3), 500)
    described = robots([0, 3, 5, 7], runs=RUNS, seed=1)
    assert described.uid.shape == (RUNS, ROBOTS)
    python, native = PVMController(PVMConfig(**options)), native_pvm_controller(**options)
    python.reset(described)
    native.reset(robots([0, 3, 5, 7], runs=RUNS, seed=1))  # fresh generators, the same seeds
    for tick in range(light.shape[0]):
        inputs = Sensing(light[tick], count[tick], data[tick], types[tick], dist[tick])
        expected, got = python.step(tick, inputs), native.step(tick, inputs)
        for name in ("motors", "message", "message_type", "transmit", "state"):
            np.testing.assert_array_equal(
                getattr(expected, name), getattr(got, name), err_msg=f"{name} at tick {tick}"
            )
    np.testing.assert_array_equal(python.success()[1], native.success()[1])


def test_a_random_initial_turn_is_one_direction_per_run():
    config = noisy_world(12, seed=2)
    world = World(config, runs=8)
    world.attach(native_pvm_controller(algorithm="pvm", initial_turn="random"))
    left_turners = np.zeros((8, 12), bool)
    right_turners = np.zeros((8, 12), bool)
    for _ in range(200):
        world.run(1)
        left, right = world.motors[..., 0], world.motors[..., 1]
        left_turners |= (left > 0) & (right == 0)
        right_turners |= (left == 0) & (right > 0)
    runs_left, runs_right = left_turners.any(axis=1), right_turners.any(axis=1)
    assert not (runs_left & runs_right).any(), "a run's robots all turn the same way"
    assert runs_left.any() and runs_right.any(), "the direction varies between runs"


class SteppedFromPython(Controller):
    """A C program driven through its Python step() (as a caller without a world would)."""

    def __init__(self, inner) -> None:
        self.inner = inner

    def reset(self, robots_):
        self.inner.reset(robots_)

    def step(self, tick, sensing):
        return self.inner.step(tick, sensing)


def test_stepping_from_python_equals_the_compiled_loop():
    options = dict(algorithm="cs-cpvm", initial_turn="left", **SHORT)
    compiled, stepped = World(noisy_world(), runs=2), World(noisy_world(), runs=2)
    compiled.attach(native_pvm_controller(**options))
    stepped.attach(SteppedFromPython(native_pvm_controller(**options)))
    assert stepped.c_runner is None
    compiled.run(400)
    for _ in range(400):
        stepped.step()
    assert_same(compiled, stepped)


def test_world_step_and_run_agree_and_chunks_of_runs_do_not_matter():
    options = dict(algorithm="s-cpvm", initial_turn="right", **SHORT)
    whole = World(noisy_world(), runs=4)
    whole.attach(native_pvm_controller(**options))
    assert len(whole.controller.libraries) >= 1
    for _ in range(50):
        whole.step()
    whole.run(550)
    parts = []
    for first in (0, 2):
        part = World(noisy_world(), runs=2, first_run=first)
        part.attach(native_pvm_controller(**options))
        part.run(600)
        parts.append(part)
    np.testing.assert_array_equal(whole.x, np.concatenate([p.x for p in parts]))
    np.testing.assert_array_equal(whole.disp, np.concatenate([p.disp for p in parts]))

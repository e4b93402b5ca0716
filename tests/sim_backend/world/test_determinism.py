"""Determinism: results are a pure function of configuration and seed, whatever the chunking;
the compiled multi-tick path equals stepping the controller from Python."""

import numpy as np
import pytest

from sim_backend.controllers.pvm import PVMConfig, PVMController
from sim_backend.study.config import Condition, StudyConfig
from sim_backend.study.runner import run_chunk
from sim_backend.world.config import CommsConfig, LightConfig, MotionConfig, WorldConfig
from sim_backend.world.errors import WorldRunError
from sim_backend.world.world import World

NOISY = WorldConfig(
    robots=30,
    comms=CommsConfig(msg_success=0.8, distance_noise_mm=10),
    light=LightConfig(noise_sd=1.0),
    motion=MotionConfig(preset="kilobot"),
    seed=7,
)


def finish(config, runs, first_run=0, ticks=800, fused=True, algorithm="s-cpvm"):
    world = World(config, runs=runs, first_run=first_run)
    controller = PVMController(PVMConfig(algorithm=algorithm))
    world.attach(controller)
    world.run(ticks, fused=fused)
    return world, controller


def test_same_seed_same_result_and_another_seed_differs():
    a, _ = finish(NOISY, 3)
    b, _ = finish(NOISY, 3)
    c, _ = finish(NOISY.model_copy(update={"seed": 8}), 3)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.th, b.th)
    assert not np.array_equal(a.x, c.x)


def test_chunks_of_runs_give_identical_rows():
    whole, cw = finish(NOISY, 6)
    first, cf = finish(NOISY, 2, first_run=0)
    rest, cr = finish(NOISY, 4, first_run=2)
    assert np.array_equal(whole.x, np.concatenate([first.x, rest.x]))
    assert np.array_equal(whole.y, np.concatenate([first.y, rest.y]))
    assert np.array_equal(cw.cstate, np.concatenate([cf.cstate, cr.cstate]))


def test_study_chunks_are_independent_of_chunk_size():
    study = StudyConfig(runs=5, robots=12, duration_s=20, chunk_runs=5, algorithms=("cs-cpvm",))
    condition = Condition(distance_noise=5, msg_success=0.8)
    whole = run_chunk(study, "cs-cpvm", condition, 0, 5)
    parts = [
        run_chunk(study, "cs-cpvm", condition, first, size)
        for first, size in ((0, 2), (2, 2), (4, 1))
    ]
    import pandas as pd

    pd.testing.assert_frame_equal(whole.runs, pd.concat([p.runs for p in parts], ignore_index=True))
    pd.testing.assert_frame_equal(
        whole.samples, pd.concat([p.samples for p in parts], ignore_index=True)
    )


@pytest.mark.parametrize("algorithm", ["pvm", "cpvm", "s-cpvm", "cs-cpvm"])
def test_compiled_run_equals_python_stepping(algorithm):
    fused, cf = finish(NOISY, 2, ticks=500, algorithm=algorithm)
    stepped, cs = finish(NOISY, 2, ticks=500, fused=False, algorithm=algorithm)
    assert np.array_equal(fused.x, stepped.x) and np.array_equal(fused.th, stepped.th)
    assert np.array_equal(cf.cstate, cs.cstate)
    assert np.array_equal(fused.light, stepped.light)


def test_explicit_poses_are_the_start():
    poses = np.array([[0.0, 0.0, 0.5], [100.0, 50.0, -1.0], [-200.0, 10.0, 3.0]])
    world = World(WorldConfig(robots=3), poses=poses)
    state = world.state()
    assert np.array_equal(
        np.stack([state.x_mm[0], state.y_mm[0], state.theta_rad[0]], axis=1), poses
    )
    assert state.tick == 0


def test_the_robots_own_uids_reach_the_program_and_change_nothing_else():
    # The published controllers' "only uid 0 transmits": with uids 0..n-1 robot 0 transmits;
    # given as 5..9 nobody does, so the same start (close enough to hear each other) diverges.
    config = WorldConfig(robots=5, seed=4, formation={"kind": "grid", "spacing_mm": 45.0})
    options = {"algorithm": "s-cpvm", "transmitters": "uid0"}
    worlds = {}
    for name, uids in (
        ("default", None),
        ("zero first", [0, 6, 7, 8, 9]),
        ("own", [5, 6, 7, 8, 9]),
    ):
        world = World(config, runs=2, uids=uids)
        world.attach(PVMController(PVMConfig(**options)))
        world.run(600)
        worlds[name] = world
    assert worlds["own"].uid.tolist() == [[5, 6, 7, 8, 9]] * 2
    assert np.array_equal(worlds["default"].x, worlds["zero first"].x)
    assert not np.array_equal(worlds["default"].x, worlds["own"].x)
    with pytest.raises(WorldRunError, match="5 distinct uids needed"):
        World(config, uids=[1, 1, 2, 3, 4])
    with pytest.raises(WorldRunError, match="each must be 0..65535"):
        World(config, uids=[1, 2, 3, 4, 70_000])

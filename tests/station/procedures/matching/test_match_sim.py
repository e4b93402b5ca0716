"""The comparison on simulated trials: the simulator against itself, against runs of its own,
and against a run with one broken robot."""

import numpy as np
import pandas as pd
import pytest

from station.procedures.matching import compare
from tests.station.procedures.matching.conftest import (
    FAULTS,
    MEMBERS,
    as_real,
    context,
    farthest_robot,
    simulate,
)


def test_the_simulator_matched_with_itself_shows_no_divergence():
    # Same seed, same start, no noise: simulated again, the "real" run comes out the same, so
    # an ensemble of that run (three times over) holds it exactly. (Sampled every 15 ticks:
    # a world of one run pays its kernel's start-up at every sample.)
    real = simulate(1, first_run=0, duration_s=60.0, sample_every=15)
    again = simulate(1, first_run=0, duration_s=60.0, sample_every=15)
    copies = pd.concat([again.assign(run=k) for k in range(3)], ignore_index=True)
    result = compare(real, copies, context())
    envelope = result.envelope
    assert np.nanmax(envelope.series.distance_mm) == 0.0
    assert np.nanmax(envelope.series.spread_mm) == 0.0
    assert envelope.swarm_share_inside == 1.0
    assert result.swarm.final.test.real_mm == 0.0
    assert result.swarm.final.test.p_value == 1.0
    assert result.swarm.convergence.best_rmse == pytest.approx(0.0, abs=1e-9)
    for measured in (result.motion.straight, result.motion.left, result.motion.right):
        assert np.allclose(measured.rate, measured.sim_rate, equal_nan=True)
    assert result.headline == "agree"


def test_runs_of_the_simulator_itself_agree_for_most_members(pool):
    # Each member in turn is the "real" run against the other 24: exchangeable with them, so
    # only the rank tests' false alarms (5% each) may say "disagree".
    members = pool[pool["run"] < MEMBERS]
    headlines = [
        compare(as_real(members, k), members[members["run"] != k], context()).headline
        for k in range(8)
    ]
    assert headlines.count("agree") >= 6, headlines


@pytest.mark.parametrize("run", sorted(FAULTS), ids=["dead motors", "half speed", "quarter speed"])
def test_a_broken_robot_is_named_and_the_match_disagrees(pool, ensemble, run):
    broken, factor = farthest_robot(), FAULTS[run]
    result = compare(as_real(pool, run), ensemble, context())
    assert broken in result.envelope.most_divergent
    assert result.headline == "disagree"
    failing = {c.name for c in result.verdict.failing}
    assert "robot_motion" in failing
    motion = result.motion
    row = int(np.flatnonzero(motion.uid == broken)[0])
    if factor < 0.3:  # dead, or too slow for a segment: less far than any copy
        assert motion.segments[row] == 0
        assert motion.moved_mm[row] < motion.sim_least_moved_mm[row]
        assert f"uid {broken} never drove or pivoted" in result.verdict.failing[-1].text
    else:
        for measured in (motion.straight, motion.left, motion.right):
            if measured.segments[row]:
                assert measured.error[row] == pytest.approx(factor - 1, abs=0.05)
    others = np.delete(np.arange(len(motion.uid)), row)
    driven = motion.straight.segments[others] >= 2  # the others drive as the model says
    assert np.allclose(motion.straight.error[others][driven], 0.0, atol=0.1)


def test_the_camera_measures_what_the_model_assumes_for_robots_that_differ():
    # The kilobot preset gives every robot its own motor response; a match's context takes
    # them from the world, and the measured speeds and pivot rates come out the same.
    from sim_backend.controllers.pvm import PVMConfig, PVMController
    from sim_backend.world.config import WorldConfig
    from sim_backend.world.trajectory import iter_samples, trajectory_rows
    from sim_backend.world.world import World
    from station.procedures.matching import MatchSettings
    from station.procedures.matching.align import align
    from station.procedures.matching.model import assumed_rates
    from station.procedures.matching.motion import compare_motion

    config = WorldConfig(robots=10, seed=8, motion={"preset": "kilobot"})
    world = World(config, runs=2)
    world.attach(PVMController(PVMConfig(algorithm="cpvm")))
    table = pd.concat(
        [trajectory_rows(s, world.uid) for s in iter_samples(world, 150 * 31, 3)],
        ignore_index=True,
    )
    for run in range(2):
        speed, pivots = assumed_rates(world, run)
        real = as_real(table, run)
        motion = compare_motion(
            align(real, real),
            np.array([speed[u] for u in range(10)]),
            np.array([pivots[u] for u in range(10)]),
            MatchSettings(),
        )
        assert np.ptp(motion.straight.assumed) > 1.0  # the robots do differ
        for measured in (motion.straight, motion.left, motion.right):
            enough = measured.segments >= 2
            assert enough.sum() >= 4, measured.segments
            assert np.all(np.abs(measured.error[enough]) < 0.05), measured.error

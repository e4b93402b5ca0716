"""The verdict's swarm checks: the successes themselves are tested, and the swarm's two rank
tests together keep the false alarms of one."""

import numpy as np

from station.procedures.matching import MatchContext, compare
from station.procedures.matching.motion import Measured, RobotMotion
from station.procedures.matching.stats import least_p_test, pool_p_values
from station.procedures.matching.synthetic import table, walk
from station.procedures.matching.verdict import STUCK_MIN_COPIES, SWARM_ALPHA, motion_outliers

ROBOTS = 20


def declared(runs: int, succeeded: int, rng: np.random.Generator) -> np.ndarray:
    """States (runs, samples, robots): ``succeeded`` robots of each run declare success (1)
    from a random time of the second half of a 60 s run at 10 samples/s."""
    states = np.zeros((runs, 601, ROBOTS), dtype=np.int8)
    for run in range(runs):  # a few runs of a test's fixture
        who = rng.choice(ROBOTS, succeeded, replace=False)
        since = rng.integers(300, 600, succeeded)
        for robot, first in zip(who, since, strict=True):
            states[run, first:, robot] = 1
    return states


def test_a_swarm_with_no_success_disagrees_with_an_ensemble_where_seven_succeed():
    # 20 robots: 7 successes never reach half, so the time to half success is inf on both
    # sides; the count and the curve of successes still tell the runs apart.
    rng = np.random.default_rng(3)
    start = np.column_stack(
        [
            rng.uniform(-300, 300, ROBOTS),
            rng.uniform(-200, 200, ROBOTS),
            rng.uniform(-np.pi, np.pi, ROBOTS),
        ]
    )
    ensemble = table(walk(rng, 49, ROBOTS, 60.0, 10.0, 7.0, 20.0, start=start))
    ensemble["state"] = declared(49, 7, rng).ravel()
    real = table(walk(rng, 1, ROBOTS, 60.0, 10.0, 7.0, 20.0, start=start))
    context = MatchContext(
        field=lambda x, y: np.hypot(x, y),
        minimum_mm=(2000.0, 2000.0),  # out of reach: successes are declared only
        success_radius_mm=50.0,
        assumed_speed_mm_s=7.0,
        assumed_pivot_deg_s=20.0,
        success_state=1,
    )
    result = compare(real, ensemble, context)
    successes = result.swarm.successes
    assert successes.real.count[0] == 0 and np.median(successes.sim.count) == 7
    assert np.isinf(successes.real.half_s[0]) and np.isinf(successes.sim.half_s).all()
    assert successes.test.p_value == 1 / 50  # farther from the simulated curves than any
    failing = {c.name: c for c in result.verdict.failing}
    assert result.headline == "disagree" and "successes" in failing
    assert "successes: 0 robots (the simulated runs' median 7" in failing["successes"].text


def test_the_swarm_s_two_rank_tests_joined_keep_the_false_alarms_of_one():
    # Exchangeable pools of 51 runs, two independent statistics each: either test alone says
    # disagree about 2 times in 51, both as two tests about 4; joined, the same as one.
    rng = np.random.default_rng(8)
    pools = 4000
    first, second = rng.random((pools, 51)), rng.random((pools, 51))
    alone = np.array([pool_p_values(s)[0] for s in first])
    joined = np.array([least_p_test(a, b)[1] for a, b in zip(first, second, strict=True)])
    either = np.array(
        [min(pool_p_values(a)[0], pool_p_values(b)[0]) for a, b in zip(first, second, strict=True)]
    )
    rate = {
        name: np.mean(p < SWARM_ALPHA)
        for name, p in [("alone", alone), ("joined", joined), ("either", either)]
    }
    assert abs(rate["alone"] - 2 / 51) < 0.015, rate
    assert abs(rate["joined"] - 2 / 51) < 0.015, rate
    assert rate["either"] > 1.5 * rate["joined"], rate


def test_less_far_than_every_copy_names_a_robot_only_with_enough_copies():
    """Below every one of N exchangeable copies happens by chance one time in N + 1: with
    the demo's 3 runs it would name one robot in four that moved as its copies did."""
    motion = stuck_candidate(copies=3)
    assert motion_outliers(motion).tolist() == []
    motion = stuck_candidate(copies=STUCK_MIN_COPIES)
    assert motion_outliers(motion).tolist() == [7]


def stuck_candidate(copies: int) -> RobotMotion:
    """One robot (uid 7) with no measured segment that got 30 mm from its start, its copies
    40 mm (median; not four times as far) and 31 mm at least."""
    none = Measured(
        rate=np.array([np.nan]),
        segments=np.array([0]),
        assumed=np.array([7.0]),
        error=np.array([np.nan]),
        sim_rate=np.array([7.0]),
    )
    return RobotMotion(
        uid=np.array([7]),
        straight=none,
        left=none,
        right=none,
        sim_segments=np.array([3.0]),
        moved_mm=np.array([30.0]),
        sim_moved_mm=np.array([40.0]),
        sim_least_moved_mm=np.array([31.0]),
        sim_copies=copies,
    )

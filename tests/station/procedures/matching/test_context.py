"""The trial's facts are checked where they are given, with the value named."""

import numpy as np
import pytest

from station.procedures.matching import MatchContext, MatchError, MatchSettings


def context(**changes):
    facts = dict(
        field=lambda x, y: x * 0.0,
        minimum_mm=(0.0, 0.0),
        success_radius_mm=33.0,
        assumed_speed_mm_s=7.0,
        assumed_pivot_deg_s=45.0,
    )
    return MatchContext(**{**facts, **changes})


def test_assumptions_per_robot_come_from_a_number_or_a_mapping():
    uids = np.array([3, 8])
    assert context().assumed_speeds(uids).tolist() == [7.0, 7.0]
    assert context().assumed_pivots(uids).tolist() == [[45.0, 45.0], [45.0, 45.0]]
    per_robot = context(assumed_pivot_deg_s={3: 40.0, 8: (50.0, 55.0), 9: 1.0})
    assert per_robot.assumed_pivots(uids).tolist() == [[40.0, 40.0], [50.0, 55.0]]


def test_a_robot_missing_from_the_assumptions_is_named():
    with pytest.raises(MatchError, match=r"assumed straight speed: no value for uid\(s\) \[8\]"):
        context(assumed_speed_mm_s={3: 7.0}).assumed_speeds(np.array([3, 8]))


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"success_radius_mm": 0.0}, "success radius must be positive"),
        ({"offset_s": float("nan")}, "offset must be a finite number"),
        ({"minimum_mm": (0.0,)}, "minimum must be"),
        ({"field": 3.0}, "field must be a function"),
    ],
)
def test_wrong_facts_are_refused(changes, message):
    with pytest.raises(MatchError, match=message):
        context(**changes)


def test_settings_refuse_unknown_keys():
    with pytest.raises(ValueError, match="coverge"):
        MatchSettings(coverge=0.8)


def test_the_thesis_preset_assumes_seven_mm_s_and_180_degrees_in_256_ticks():
    from sim_backend.world.config import WorldConfig
    from sim_backend.world.world import World
    from station.procedures.matching.model import assumed_rates

    speed, pivot = assumed_rates(World(WorldConfig(robots=4), runs=2), run=1)
    assert speed == pytest.approx(dict.fromkeys(range(4), 7.0))
    assert [pivot[u] == pytest.approx((180.0 * 31 / 256,) * 2) for u in range(4)] == [True] * 4


def test_a_robot_the_model_says_cannot_move_is_an_assumption_not_an_error():
    """A profile whose motor values lie below the robot's pivot band gives speed 0 (the weak
    robot of a lab's day): the match must go on; only a negative or NaN value is refused."""
    uids = np.array([3, 8])
    assert context(assumed_speed_mm_s={3: 7.0, 8: 0.0}).assumed_speeds(uids).tolist() == [7.0, 0.0]
    for bad in (-1.0, float("nan")):
        with pytest.raises(MatchError, match="assumed straight speed: every value must be"):
            context(assumed_speed_mm_s={3: 7.0, 8: bad}).assumed_speeds(uids)

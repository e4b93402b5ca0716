"""RW-PVM: the roulette wheel picks each factor as often as its weight says, and a factor
that is not available gives its weight to the others."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from ohc_protocol.messages import DATA_BYTES
from sim_backend.controllers.interface import Robots, Sensing
from sim_backend.controllers.pvm import PVMConfig, PVMController

ROBOTS = 1000
TICKS = 600
FACTORS = ("chosen_momentum", "chosen_cognitive", "chosen_social")


def robots(n: int = ROBOTS, seed: int = 4) -> Robots:
    uid = np.arange(n, dtype=np.int32)[None, :]
    calibration = np.full((1, n, 4), 75, np.uint8)
    return Robots(uid=uid, calibration=calibration, rngs=(np.random.default_rng(seed),))


def sensing(tick: int, neighbour: bool) -> Sensing:
    """A reading that alternates 500/501 (every decision, at an even tick, sees BETTER and no
    success can build up) and, if ``neighbour``, a message from uid 60000 at 60 mm that
    reports 100, so the social factor stays available."""
    light = np.full((1, ROBOTS), 500 + tick % 2, np.int16)
    count = np.full((1, ROBOTS), int(neighbour), np.int16)
    data = np.zeros((1, ROBOTS, 1, DATA_BYTES), np.uint8)
    data[..., 0], data[..., 1] = 100, 0
    data[..., 2], data[..., 3] = 60000 & 255, 60000 >> 8
    types = np.zeros((1, ROBOTS, 1), np.uint8)
    dist = np.full((1, ROBOTS, 1), 60, np.int16)
    return Sensing(light, count, data, types, dist)


def choices(weights, neighbour: bool) -> np.ndarray:
    """How often each factor was chosen, over every robot's decisions."""
    w_momentum, w_cognitive, w_social = weights
    controller = PVMController(
        PVMConfig(
            algorithm="rw-pvm", w_momentum=w_momentum, w_cognitive=w_cognitive, w_social=w_social
        )
    )
    controller.reset(robots())
    for tick in range(TICKS):
        controller.step(tick, sensing(tick, neighbour))
    return np.array([controller.field(name).sum() for name in FACTORS], float)


def assert_shares(counts: np.ndarray, expected) -> None:
    """Each factor's share within 4.5 binomial standard errors of its expected share."""
    total = counts.sum()
    assert total == ROBOTS * TICKS // 10, "one choice per decision, a decision every 10 ticks"
    expected = np.asarray(expected, float) / sum(expected)
    se = np.sqrt(expected * (1 - expected) / total)
    shares = counts / total
    assert np.all(np.abs(shares - expected) <= 4.5 * se + 1e-12), (shares, expected, se)


@pytest.mark.parametrize("weights", [(1.0, 2.0, 3.0), (0.5, 0.0, 0.5), (1.0, 1.0, 0.0)])
def test_choice_frequencies_match_the_weights_with_a_neighbour_to_follow(weights):
    assert_shares(choices(weights, neighbour=True), weights)


@pytest.mark.parametrize(
    "weights, expected",
    [((1.0, 2.0, 3.0), (1, 2, 0)), ((0.0, 0.0, 1.0), (1, 1, 0))],
    ids=["in-proportion", "equal-when-the-rest-weigh-0"],
)
def test_without_a_neighbour_the_social_weight_goes_to_the_others(weights, expected):
    assert_shares(choices(weights, neighbour=False), expected)


@pytest.mark.parametrize(
    "weights, message",
    [((-1.0, 1.0, 1.0), "greater than or equal to 0"), ((0.0, 0.0, 0.0), "must be positive")],
    ids=["negative", "zero-sum"],
)
def test_weights_must_be_non_negative_and_not_all_zero(weights, message):
    w_momentum, w_cognitive, w_social = weights
    with pytest.raises(ValidationError, match=message):
        PVMConfig(
            algorithm="rw-pvm", w_momentum=w_momentum, w_cognitive=w_cognitive, w_social=w_social
        )

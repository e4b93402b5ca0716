"""The sim backend with the virtual lab's physical robots, filmed with tags and tracked by a roster."""

import numpy as np
import pytest

from ohc_protocol.calib import calib_turn_left
from sim_backend.world.config import WorldConfig
from station.backend import BackendError
from station.backend.sim import SimBackend
from vision_tracker.roster import Roster


def test_physical_robots_have_truths_and_move_by_them():
    world = WorldConfig(robots=4, seed=5)
    with SimBackend(world, physical=True) as backend:
        truths = backend.truths
        assert truths is not None and truths.robots == 4
        assert np.array_equal(backend.live.world.profiles[0], truths.motor_table)
        start = backend.live.poses()[2]
        backend.calibrate(calib_turn_left(70), 0.2)
        backend.clock.wait(2.0)
        turned = np.angle(np.exp(1j * (backend.live.poses()[2] - start)))
        assert np.unique(np.round(turned, 4)).size == 4  # each robot at its own rate
    with SimBackend(world) as plain:
        assert plain.truths is None


def test_a_roster_of_tags_tracks_robots_by_tag_whatever_their_uids():
    world = WorldConfig(robots=3, seed=2)
    tags = [40, 7, 19]
    backend = SimBackend(
        world, uids=[5, 5, 9], tracked=True, tags=tags, roster=Roster.from_tags(tags)
    )
    with backend:
        assert sorted(backend.uids) == sorted(tags)
        batch = next(iter(backend.observe(0.2)))
        x, y, _ = backend.live.poses()
        order = np.argsort(batch.uid)
        assert list(batch.uid[order]) == [7, 19, 40]
        rows = [1, 2, 0]  # the robots carrying tags 7, 19, 40
        assert np.allclose(batch.x_mm[order], x[rows], atol=1.0)
        assert np.allclose(batch.y_mm[order], y[rows], atol=1.0)


def test_tags_are_refused_without_tracking_and_must_be_distinct():
    with pytest.raises(BackendError, match="tracked"):
        SimBackend(WorldConfig(robots=2), tags=[1, 2])
    with pytest.raises(BackendError, match="distinct"):
        SimBackend(WorldConfig(robots=2), tracked=True, tags=[1, 1])

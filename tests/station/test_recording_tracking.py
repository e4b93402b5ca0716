"""Trails keep each robot's recent positions in order, with unknown uids ignored."""

import numpy as np

from station.recording import Trails


def test_trails_are_ordered_oldest_first_and_bounded():
    trails = Trails(np.array([7, 3]), length=3)
    for k in range(5):
        trails.push(np.array([3, 7, 99]), np.array([k, 10.0 + k, 0.0]), np.zeros(3))
    strips, uids = trails.strips()
    assert uids.tolist() == [3, 7]
    assert strips[0][:, 0].tolist() == [2.0, 3.0, 4.0]
    assert strips[1][:, 0].tolist() == [12.0, 13.0, 14.0]


def test_a_robot_missing_from_frames_leaves_a_shorter_trail():
    trails = Trails(np.array([1, 2]), length=4)
    trails.push(np.array([1, 2]), np.array([0.0, 5.0]), np.zeros(2))
    trails.push(np.array([1]), np.array([1.0]), np.zeros(1))
    trails.push(np.array([1]), np.array([2.0]), np.zeros(1))
    strips, uids = trails.strips()
    assert uids.tolist() == [1]  # robot 2 has a single point: no line yet
    assert strips[0][:, 0].tolist() == [0.0, 1.0, 2.0]

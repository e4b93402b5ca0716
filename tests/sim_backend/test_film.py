"""The filming kit writes frames, an empty frame, a roster and the truth that match one another."""

import csv

import cv2
import numpy as np
import pandas as pd

from sim_backend.virtual_lab.film import film, scripted_states
from vision_tracker.roster import Roster


def test_film_writes_a_consistent_kit(tmp_path):
    film(tmp_path, robots=3, frames=2, seed=1, noise=2.0)
    frames = sorted((tmp_path / "frames").iterdir())
    assert [f.name for f in frames] == ["0000.png", "0001.png"]
    assert cv2.imread(str(frames[0]), cv2.IMREAD_GRAYSCALE).shape == (1080, 1920)
    assert (tmp_path / "empty.png").is_file()
    assert Roster.load(tmp_path / "roster.toml").uids.tolist() == [100, 101, 102]
    truth = pd.read_csv(tmp_path / "truth.csv")
    assert len(truth) == 6 and sorted(set(truth.t_s)) == [0.0, 1 / 30]


def test_truth_csv_holds_plain_numbers_equal_to_the_scripted_poses(tmp_path):
    film(tmp_path, robots=4, frames=3, seed=2, noise=0.0)
    with (tmp_path / "truth.csv").open(newline="") as file:
        rows = list(csv.DictReader(file))
    assert list(rows[0]) == ["t_s", "uid", "x_mm", "y_mm", "theta_rad"]
    got = np.array([[float(row[name]) for name in rows[0]] for row in rows])
    expected = np.array(
        [
            [t, 100 + tag, x, y, theta]
            for t, state in scripted_states(4, 3, 2)
            for tag, x, y, theta in zip(
                state.tag_ids, state.x_mm, state.y_mm, state.theta_rad, strict=True
            )
        ]
    )
    assert np.array_equal(got, expected)  # every digit round-trips
    assert all(row["uid"].isdigit() for row in rows)
    truth = pd.read_csv(tmp_path / "truth.csv")
    assert all(dtype.kind in "if" for dtype in truth.dtypes)

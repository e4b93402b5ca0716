"""The filming kit writes frames, an empty frame, a roster and the truth that match one another."""

import cv2
import pandas as pd

from sim_backend.virtual_lab.film import film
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

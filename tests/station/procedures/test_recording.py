"""A recording written with station.procedures.recording reads back with its entities and timelines."""

import numpy as np
import pytest
import rerun as rr

from station.procedures.recording import open_recording, read_entities, recording_ids, set_time


def test_written_points_read_back(tmp_path):
    path = tmp_path / "trial.rrd"
    positions = np.array([[1.0, 2.0], [3.0, 4.0]])
    with open_recording(path, recording_id="trial-1") as stream:
        for tick in range(3):
            set_time(stream, tick=tick, seconds=tick / 31)
            stream.log("/sim/robots", rr.Points2D(positions + tick, labels=["0", "1"]))
    entities = read_entities(path)
    table = entities["/sim/robots"]
    assert table.num_rows == 3
    assert {"tick", "time"} <= set(table.column_names)
    last = table.column("Points2D:positions").to_pylist()[-1]
    assert np.allclose(last, positions + 2)
    assert recording_ids(path) == [("kilostation", "trial-1")]


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such recording"):
        read_entities(tmp_path / "absent.rrd")

"""The program's states compared: share of time in each and the time first reached, on
synthetic tables with known answers, and through match.json and report.md."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from sim_backend.controllers.pvm import STATE_NAMES
from station.procedures.matching import compare, write_outputs
from station.procedures.matching.align import align
from station.procedures.matching.states import compare_states
from station.procedures.trials.match import RealRun, program_state_table
from tests.station.procedures.matching.conftest import as_real, context

NAMES = ("forward", "turn", "success", "turn-around")
STATE_ROW_KEYS = {
    "name", "real_share", "ensemble_share_p2_5", "ensemble_share_p97_5", "share_outside",
    "real_first_s", "ensemble_first_p2_5_s", "ensemble_first_p97_5_s",
    "ensemble_reached_share", "first_outside",
}  # fmt: skip


def table(states: dict[tuple[int, int], list[int]]) -> pd.DataFrame:
    """A trajectory table sampled once a second (t 0..9) from {(run, uid): states}."""
    rows = [
        {
            "run": run,
            "t_s": float(t),
            "uid": uid,
            "x_mm": 10.0 * uid,
            "y_mm": float(t),
            "theta_rad": 0.0,
            "state": code,
        }  # fmt: skip
        for (run, uid), codes in states.items()
        for t, code in enumerate(codes)
    ]
    return pd.DataFrame(rows)


def test_shares_and_first_times_against_the_ensemble_s_percentiles():
    # robot 2 turns for one sample at t 3, before robot 1 turns at t 5 and stays; robot 2's
    # unread sample at t 4 counts for no state; it shows "success" at t 8 and 9
    real = table({(0, 1): [0] * 5 + [1] * 5, (0, 2): [0, 0, 0, 1, -1, 0, 0, 0, 2, 2]})
    # 40 runs: robot 1 turns at t = 2..9 (5 runs each) and stays; robot 2 goes forward
    ensemble = table(
        {
            **{(k, 1): [0] * (2 + k % 8) + [1] * (8 - k % 8) for k in range(40)},
            **{(k, 2): [0] * 10 for k in range(40)},
        }
    )
    states = compare_states(align(real, ensemble, 0.0, 1.0), NAMES)
    np.testing.assert_allclose(states.real_share, [11 / 19, 6 / 19, 2 / 19, 0.0])
    assert states.real_known_share == pytest.approx(19 / 20)
    assert states.real_first_s.tolist() == [0.0, 3.0, 8.0, np.inf]
    turn_at = 2 + np.arange(40) % 8
    np.testing.assert_allclose(states.sim_share[:, 1], (10 - turn_at) / 20)
    np.testing.assert_array_equal(states.sim_first_s[:, 1], turn_at)
    np.testing.assert_allclose(states.share_band, [[0.6, 0.95], [0.05, 0.4], [0, 0], [0, 0]])
    assert states.first_band.tolist() == [[0, 0], [2, 9], [np.inf, np.inf], [np.inf] * 2]
    # forward: 58% against 60-95%; success: reached by the real swarm alone; turn-around:
    # reached by neither side, which is no disagreement
    assert states.share_outside.tolist() == [True, False, True, False]
    assert states.first_outside.tolist() == [False, False, True, False]


def test_a_real_run_s_states_in_match_json_and_report_md(pool, ensemble, tmp_path):
    real = as_real(pool, 0)  # the program's states as a camera reading every LED would give
    kept = RealRun(tmp_path, real.rename(columns={"state": "program_state"}), (), {}, STATE_NAMES)
    program = program_state_table(kept, kept.table, STATE_NAMES)
    result = compare(real, ensemble, context(), program_states=program)
    data = json.loads(write_outputs(result, tmp_path, recording=False).json.read_text())
    states = data["states"]
    assert states["names"] == list(STATE_NAMES) and states["real_known_share"] == 1.0
    assert [set(row) for row in states["states"]] == [STATE_ROW_KEYS] * len(STATE_NAMES)
    forward = states["states"][0]
    assert (
        forward["ensemble_share_p2_5"] <= forward["real_share"] <= forward["ensemble_share_p97_5"]
    )
    assert forward["real_first_s"] == pytest.approx(result.aligned.t_s[0])
    assert not any(row["share_outside"] for row in states["states"])  # a run like the others
    assert [c["name"] for c in data["checks"]] == [c.name for c in result.verdict.checks]
    report = (tmp_path / "report.md").read_text()
    assert "## Program states (LEDs read by the camera)" in report
    assert report.count("| success |") == 1


def test_a_program_state_the_simulator_does_not_name_is_unknown(tmp_path):
    real = table({(0, 1): [0, 1, 2, -1, 0, 0, 0, 0, 0, 0]}).rename(
        columns={"state": "program_state"}
    )
    kept = RealRun(tmp_path, real, (), {}, ("turn", "dancing", "forward"))
    mapped, names = program_state_table(kept, real, STATE_NAMES)
    assert names == STATE_NAMES
    assert mapped["state"].tolist()[:4] == [1, -1, 0, -1]
    assert program_state_table(RealRun(tmp_path, real, (), {}), real, STATE_NAMES) is None

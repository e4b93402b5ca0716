"""``kilostation demo``: the lab's day end to end on a small virtual lab at 5% IR loss, every
step through the station's procedures and checked (the lab's pty, camera stream and debug
serial pty; real files)."""

from __future__ import annotations

import contextlib
import io
import json
import os

import pytest

from calibration.profiles import load_profiles
from station.apps.cli import main
from station.procedures.trials.spec import load_trial_spec
from vision_tracker.roster import Roster

ROBOTS = 6
LAB_DAY = "KILOSTATION_LAB_DAY"  # set by ``make lab-day``: the whole day, about 3 min at 8x
whole_day = pytest.mark.skipif(
    not os.environ.get(LAB_DAY),
    reason=f"the lab's whole day takes 3 min or more (10 at a busy machine's 1x): "
    f"make lab-day runs it ({LAB_DAY}=1)",
)


def run_main(argv: list[str]) -> tuple[int, str]:
    """The CLI in this process; its exit status and what it printed."""
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        status = main(argv)
    return status, printed.getvalue()


@pytest.mark.slow
@whole_day
def test_the_lab_day_checks_every_step_and_names_the_weak_robot(tmp_path):
    out = tmp_path / "demo"
    argv = ["demo", "--out", str(out), "--robots", str(ROBOTS), "--duration", "30", "--runs", "3"]
    status, printed = run_main(argv)
    assert status == 0, printed
    day = json.loads((out / "day.json").read_text())
    assert day["exit_status"] == 0 and "failed" not in day
    steps = day["steps"]
    scale = steps["time scale"]
    assert scale["tracked_share"] is not None and 0 < scale["scale"] <= 8
    # every robot verified programmed with CS-CPVM before the trial
    assert steps["upload"]["programmed"] == {str(uid): True for uid in range(1, ROBOTS + 1)}
    # every uid read, and the roster written
    assert steps["calibrate roster"]["uids"] == {str(t): t for t in range(1, ROBOTS + 1)}
    assert len(Roster.load(out / "lab" / "roster.toml")) == ROBOTS
    # every robot that can reach the targets within 5% of them; the weak one failed
    weak = day["weak_uids"]
    assert len(weak) == 1
    assert set(steps["calibrate motors"]["failed"]) == {str(weak[0])}
    for uid, errors in steps["calibrate motors"]["errors"].items():
        if int(uid) not in weak:
            assert all(abs(errors[k]) <= 5.0 for k in ("left_pct", "right_pct", "speed_pct"))
    profiles = load_profiles(out / "lab")
    motors = {uid for uid, profile in profiles.items() if profile.motors is not None}
    assert motors >= set(range(1, ROBOTS + 1)) - set(weak)
    listener = steps["calibrate distance"]["listener"]
    assert profiles[listener].distance is not None and profiles[listener].distance.written
    # both matches written; the profiles match names no robot's motion but the weak one's
    matches = day["matches"]
    assert set(matches["profiles"]["moving_unlike_the_model"]) <= set(weak)
    assert (out / "match.json").is_file() and (out / "profiles" / "match.json").is_file()
    profiled = json.loads((out / "profiles" / "match.json").read_text())
    assert sorted(profiled["trial"]["profiled_uids"]) == sorted(profiles)
    assert printed.count("matched trial: ") == 2
    assert "the day went as planned in" in printed
    spec = load_trial_spec(out / "trial.toml")  # the demo's trial, to match again
    assert (spec.program, spec.robots.count, spec.duration_s) == ("cs-cpvm", ROBOTS, 30.0)


def test_a_time_scale_the_machine_cannot_carry_fails_the_day_naming_the_step(tmp_path):
    out = tmp_path / "demo"
    argv = ["demo", "--out", str(out), "--robots", "3", "--duration", "10", "--runs", "2"]
    status, printed = run_main([*argv, "--time-scale", "400"])
    assert status == 3, printed
    day = json.loads((out / "day.json").read_text())
    assert day["exit_status"] == 3 and day["steps"]["time scale"]["scale"] == 400
    failed = day["failed"]
    assert failed["step"] in ("place clear-corners", "calibrate arena", "calibrate roster")
    assert "calibrate motors" not in day["steps"]  # the day ended at the step that failed
    assert f"demo: FAILED at {failed['why']}" in printed.splitlines()
    assert not (out / "match.json").exists()  # no trial without a calibrated swarm

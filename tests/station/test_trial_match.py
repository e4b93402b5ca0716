"""trial match end to end: a real run on a virtual lab, the ensemble, the comparison and every
file read back; a match recomputed from a kept run; Ctrl-C; a lab close to the simulator's
preset agrees and one robot with dead motors is found. The labs run 10x real time."""

from __future__ import annotations

import contextlib
import io
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import matplotlib.image
import numpy as np
import pandas as pd
import pytest

from sim_backend.controllers.pvm import STATE_NAMES as PVM_STATES
from sim_backend.virtual_lab.lab import LiveLabConfig, VirtualLab
from sim_backend.world.config import WorldConfig
from station.apps.cli import main
from station.apps.commands.demo import matched_lab_trial
from station.procedures.matching.recording import read_blueprint
from station.procedures.recording import read_entities, recording_ids
from station.procedures.trials.ensemble import START_SD_MM, read_state_names
from station.procedures.trials.spec import trial_spec_from_dict
from tests.station.procedures.matching.test_outputs import TOP_KEYS

pytestmark = pytest.mark.usefixtures("warm_kernels")

SCALE = 10.0
RUNS = 4
SPEC = 'program = "cpvm"\nduration_s = 20\nsample_hz = 5\nseed = 2\n[robots]\ncount = 5\n'
FIGURES = {"trajectories", "convergence", "envelope", "motion", "final_positions"}


def run_main(argv: list[str]) -> tuple[int, str]:
    """The CLI in this process; its exit status and what it printed."""
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        status = main(argv)
    return status, printed.getvalue()


@pytest.fixture(scope="module")
def matched(tmp_path_factory):
    """One short matched trial against a lab started for it: 5 robots, 20 lab s, 4 runs."""
    folder = tmp_path_factory.mktemp("match")
    spec = folder / "trial.toml"
    spec.write_text(SPEC)
    out = folder / "out"
    argv = ["trial", "match", str(spec), "--real", "virtual", "--time-scale", str(SCALE)]
    status, printed = run_main([*argv, "--runs", str(RUNS), "--out", str(out)])
    return status, printed, spec, out


def test_a_matched_trial_through_the_cli_prints_the_headline_and_where_the_files_are(matched):
    status, printed, _, out = matched
    assert status == 0, printed
    lines = printed.splitlines()
    headline = json.loads((out / "match.json").read_text())["headline"]
    assert lines[0].startswith("trial match (real): cpvm, 5 robots on virtual, ")
    assert lines[1] == f"matched trial: {headline.upper()}"
    assert "most divergent robots: uid " in printed
    assert lines[-1] == f"open the recording: rerun {out / 'match.rrd'}"


def test_the_match_counts_successes_by_the_rule_the_trial_counted_them(matched):
    _, _, _, out = matched
    rule = json.loads((out / "real" / "summary.json").read_text())["success_rule"]
    counted = json.loads((out / "match.json").read_text())["successes"]
    assert (counted["still_s"], counted["still_mm"]) == (rule["still_s"], rule["still_mm"])
    assert (counted["still_s"], counted["radius_mm"]) == (10.0, rule["radius_mm"])
    report = (out / "report.md").read_text()
    assert f"{rule['still_s']:g} s, or declared" in report


def test_the_real_run_is_kept_with_the_poses_at_run(matched):
    _, _, _, out = matched
    real = out / "real"
    summary = json.loads((real / "summary.json").read_text())
    assert summary["backend"] == "virtual" and summary["interrupted"] is False
    table = pd.read_parquet(real / "trajectory.parquet")
    first = table[table["t_s"] == table["t_s"].min()]
    assert first["t_s"].iloc[0] <= 0.0 and len(first) == 5  # seen before RUN
    assert np.isfinite(first[["x_mm", "y_mm"]].to_numpy()).all()
    assert table["t_s"].max() > 19.0
    assert "/real/arena/robots" in read_entities(real / "trial.rrd", content="/real/**")


def test_the_ensemble_starts_at_run_from_the_first_tracked_poses(matched):
    _, _, _, out = matched
    path = out / "ensemble" / "trajectory.parquet"
    ensemble = pd.read_parquet(path)
    real = pd.read_parquet(out / "real" / "trajectory.parquet")
    assert sorted(ensemble["run"].unique()) == list(range(RUNS))
    assert sorted(ensemble["uid"].unique()) == sorted(real["uid"].unique())
    assert ensemble["t_s"].min() == 0.0
    assert ensemble["t_s"].max() == pytest.approx(real["t_s"].max(), abs=1 / 31)
    assert (ensemble["tick"] == np.rint(ensemble["t_s"] * 31)).all()
    assert read_state_names(path) == PVM_STATES
    seen = real[real["t_s"] == real["t_s"].min()].set_index("uid")[["x_mm", "y_mm"]]
    starts = ensemble[ensemble["tick"] == 0].set_index(["run", "uid"])[["x_mm", "y_mm"]]
    off = starts.to_numpy() - seen.loc[starts.index.get_level_values("uid")].to_numpy()
    assert np.abs(off).max() < 6 * START_SD_MM  # about the camera's error, not a copy
    assert np.abs(off).max() > 0.0
    later = ensemble[ensemble["t_s"] == ensemble["t_s"].max()]
    assert later.groupby("uid")["x_mm"].nunique().min() == RUNS  # every run its own


def test_match_json_the_report_and_the_figures_read_back(matched):
    _, _, _, out = matched
    data = json.loads((out / "match.json").read_text())
    assert set(data) == TOP_KEYS
    assert data["alignment"]["ensemble_runs"] == RUNS and data["alignment"]["robots"] == 5
    trial = data["trial"]
    assert trial["program"] == "cpvm" and trial["ensemble_runs"] == RUNS
    assert trial["ensemble_file"] == "ensemble/trajectory.parquet"
    assert trial["declared_successes_counted"] is False  # a camera's run: the same rule for both
    assert trial["start_poses_tracked_s"] <= 0.0
    assert set(data["files"]["figures"]) == FIGURES
    report = (out / "report.md").read_text()
    for name in data["files"]["figures"].values():
        assert min(matplotlib.image.imread(out / name).shape[:2]) > 300
        assert f"]({name})" in report
    assert f"matched trial: {data['headline'].upper()}" in report
    assert "## Trial" in report and "- ensemble_runs: 4" in report
    # CPVM's states as the camera read them from the LEDs, against the ensemble's
    states = data["states"]
    assert states["names"] == ["forward", "turn", "turn-around", "collision-wait", "success"]
    assert states["real_known_share"] > 0.5
    assert sum(row["real_share"] for row in states["states"]) == pytest.approx(1.0)
    assert states["states"][0]["real_first_s"] is not None  # every robot starts forward
    assert "## Program states (LEDs read by the camera)" in report


def test_the_recording_holds_real_and_simulated_side_by_side(matched):
    _, _, _, out = matched
    recording = out / "match.rrd"
    assert recording_ids(recording) == [("kilostation", "match-cpvm-seed2")]
    entities = set(read_entities(recording))
    expected = {f"/{side}/arena/robots" for side in ("real", "sim")} | {
        "/sim/arena/envelope",
        "/divergence/distance_mm",
        "/divergence/robots_inside",
        "/convergence/best/real",
    }
    assert expected <= entities
    views = {view["name"]: view["origin"] for view in read_blueprint(recording)["views"]}
    assert views["real"] == "/real/arena" and views["simulated (median run)"] == "/sim/arena"
    assert views["overlay"] == "/"


def test_real_from_recomputes_the_same_match_without_a_swarm(matched, tmp_path):
    _, _, spec, out = matched
    again = tmp_path / "again"
    argv = ["trial", "match", str(spec), "--real-from", str(out), "--runs", str(RUNS)]
    status, printed = run_main([*argv, "--out", str(again)])
    assert status == 0, printed
    assert "(real)" not in printed  # no real run this time
    for name in ("trajectory.parquet", "trial.rrd", "summary.json"):
        assert (again / "real" / name).read_bytes() == (out / "real" / name).read_bytes()
    first, second = (json.loads((folder / "match.json").read_text()) for folder in (out, again))
    first["trial"].pop("real_run")
    second["trial"].pop("real_run")
    assert first == second  # the ensemble is a pure function of the spec and the kept run


def test_real_from_refuses_options_that_reach_a_swarm(matched, tmp_path, capsys):
    _, _, spec, out = matched
    argv = ["trial", "match", str(spec), "--real-from", str(out), "--out", str(tmp_path / "o")]
    assert main([*argv, "--real", "virtual", "--time-scale", "5"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--real, --time-scale cannot be used with --real-from" in err
    assert main(["trial", "match", str(spec), "--out", str(tmp_path / "o")]) == 2
    assert "give --real virtual|real, or --real-from DIR" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_ctrl_c_keeps_the_real_run_and_it_can_be_matched_later(tmp_path):
    spec = tmp_path / "trial.toml"
    spec.write_text(SPEC.replace("duration_s = 20", "duration_s = 600"))
    out = tmp_path / "out"
    script = Path(sys.executable).with_name("kilostation")
    process = subprocess.Popen(
        [str(script), "trial", "match", str(spec), "--real", "virtual", "--time-scale", "2",
         "--runs", str(RUNS), "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    deadline = time.monotonic() + 180
    while not (out / "real" / "trajectory.segments").exists() and time.monotonic() < deadline:
        time.sleep(0.2)
    time.sleep(4.0)  # some lab seconds of the real run
    process.send_signal(signal.SIGINT)
    printed, err = process.communicate(timeout=120)
    assert process.returncode == 130, err
    assert "safe stop (interrupted)" in err and f"--real-from {out}" in err
    summary = json.loads((out / "real" / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["samples"] > 3
    assert not (out / "match.json").exists() and not (out / "ensemble").exists()
    status, printed = run_main(
        ["trial", "match", str(spec), "--real-from", str(out), "--out", str(out)]
    )
    assert status == 0, printed
    data = json.loads((out / "match.json").read_text())
    assert data["trial"]["real_interrupted"] is True
    assert data["alignment"]["end_s"] < 600.0


def close_to_the_preset(seed: int, **options) -> LiveLabConfig:
    """A lab whose robots move as the simulator's thesis preset says (no hidden truths)."""
    return LiveLabConfig(
        robots=10, time_scale=SCALE, seed=seed, truths=False, world=WorldConfig(), **options
    )


def lab_match(tmp_path: Path, seed: int, faults: dict[int, float]) -> dict:
    """A matched trial of CS-CPVM (90 lab s, 40 runs: enough for the swarm's joint rank test
    to be able to fail) on such a lab; match.json's content."""
    spec = {"program": "cs-cpvm", "duration_s": 90.0, "sample_hz": 10, "seed": seed}
    spec = trial_spec_from_dict({**spec, "robots": {"count": 10}})
    config = close_to_the_preset(seed, faults=faults)
    assert matched_lab_trial(config, spec, tmp_path, 40, "test") == 0
    return json.loads((tmp_path / "match.json").read_text())


@pytest.mark.slow
@pytest.mark.parametrize("seed", [2])  # the seed CI failed on by a collision; more: bench_match
def test_a_lab_close_to_the_preset_agrees(tmp_path, seed):
    data = lab_match(tmp_path, seed, {})
    assert data["headline"] == "agree", data["summary"]


@pytest.mark.slow
@pytest.mark.parametrize("share", [0.0, 0.5], ids=["dead motors", "half speed"])
def test_a_broken_robot_is_named_and_the_match_disagrees(tmp_path, share):
    with VirtualLab(close_to_the_preset(3, camera=False)) as probe:
        _, x, y, _ = probe.poses()
    broken = int(np.argmax(np.hypot(x, y))) + 1  # the robot farthest from the minimum
    data = lab_match(tmp_path, 3, {broken: share})
    assert data["headline"] == "disagree", data["summary"]
    assert broken in data["envelope"]["most_divergent"], data["summary"]
    failing = {check["name"]: check["text"] for check in data["checks"] if check["fails"]}
    said = "never drove or pivoted" if share == 0.0 else "drove"
    assert f"uid {broken} {said}" in failing["robot_motion"], failing
    motion = next(robot for robot in data["motion"]["robots"] if robot["uid"] == broken)
    if share == 0.0:  # pushed at most a little, while its copies went their ways
        assert motion["moved_mm"] < 0.25 * motion["sim_moved_mm"], motion

"""``kilostation trial run`` and the runner: what a trial writes, and how it ends early."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from sim_backend.programs.stand_in import write_stand_in
from station.apps.cli import main
from station.procedures.recording import read_entities, recording_ids

SPEC = """
program = "s-cpvm"
duration_s = {duration}
sample_hz = 5
seed = 7

[robots]
count = 8

[[start]]
command = "run"
duration_s = 1.0

[[end]]
command = "pause"
duration_s = 1.0
"""

COLUMNS = ["run", "t_s", "tick", "uid", "x_mm", "y_mm", "theta_rad", "state"]


def write_spec(tmp_path: Path, duration: float = 12.0, text: str = SPEC) -> Path:
    path = tmp_path / "trial.toml"
    path.write_text(text.format(duration=duration))
    return path


def test_a_sim_trial_writes_trajectory_recording_and_summary(tmp_path, capsys):
    out = tmp_path / "out"
    assert (
        main(["trial", "run", str(write_spec(tmp_path)), "--backend", "sim", "--out", str(out)])
        == 0
    )
    assert "s-cpvm, 8 robots on sim, 12.0 lab s" in capsys.readouterr().out
    trajectory = pd.read_parquet(out / "trajectory.parquet")
    assert list(trajectory.columns) == [*COLUMNS, "light"]
    assert sorted(trajectory["uid"].unique()) == list(range(1, 9))
    samples = trajectory.groupby("t_s").size()
    assert samples.eq(8).all() and samples.index.min() == pytest.approx(1.0)
    assert samples.index.max() == pytest.approx(12.0)
    assert np.allclose(np.diff(samples.index), 0.2, atol=1 / 31)
    assert (trajectory["tick"] == np.round(trajectory["t_s"] * 31)).all()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["backend"] == "sim" and summary["program"] == "s-cpvm"
    assert summary["interrupted"] is False and summary["error"] is None
    assert summary["robots"] == 8 and summary["samples"] == len(samples)
    assert set(summary["final_distance_to_minimum_mm"]) == {str(u) for u in range(1, 9)}
    last = trajectory[trajectory["t_s"] == samples.index.max()].sort_values("uid")
    distances = np.hypot(last["x_mm"], last["y_mm"]).to_numpy()  # the parabola's minimum: 0, 0
    assert np.allclose(
        [summary["final_distance_to_minimum_mm"][str(u)] for u in last["uid"]], distances
    )
    assert "declared_successes" in summary and summary["state_names"][-1] == "success"
    meta = pq.read_schema(out / "trajectory.parquet").metadata
    assert json.loads(meta[b"kilostation.state_names"]) == summary["state_names"]
    entities = read_entities(out / "trial.rrd", content="/sim/**")
    assert {"/sim/arena", "/sim/arena/field", "/sim/arena/robots", "/sim/arena/trails"} <= set(
        entities
    )
    robots = entities["/sim/arena/robots"]
    assert robots.num_rows == len(samples)
    assert robots.column("Points2D:labels").to_pylist()[-1] == [str(u) for u in range(1, 9)]
    final = np.array(robots.column("Points2D:positions").to_pylist()[-1])
    assert np.allclose(final, np.column_stack([last["x_mm"], -last["y_mm"]]), atol=1e-3)
    assert recording_ids(out / "trial.rrd") == [("kilostation", "sim-s-cpvm-seed7")]


@pytest.mark.parametrize("backend", ["sim", "virtual"])
def test_an_image_no_program_has_leaves_the_robots_idle_and_the_station_warns(
    tmp_path, capsys, backend, warm_kernels
):
    write_stand_in("mystery", tmp_path / "mystery.hex")
    spec = write_spec(tmp_path, 6.0, SPEC.replace('"s-cpvm"', '"mystery.hex"'))
    out = tmp_path / "out"
    scale = ["--time-scale", "10"] if backend == "virtual" else []
    assert main(["trial", "run", str(spec), "--backend", backend, "--out", str(out), *scale]) == 0
    err = capsys.readouterr().err
    assert "program 'mystery.hex': its image" in err and "is not a registered program" in err
    assert "no robot moved more than 5 mm during the trial" in err
    trajectory = pd.read_parquet(out / "trajectory.parquet")
    spread = trajectory.groupby("uid")[["x_mm", "y_mm"]].agg(lambda v: v.max() - v.min())
    assert spread.to_numpy().max() < (0.5 if backend == "virtual" else 1e-9)  # tracking jitter
    assert json.loads((out / "summary.json").read_text())["successes"] == 0


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (SPEC + "\nsampel_hz = 3\n", "sampel_hz: Extra inputs are not permitted"),
        (
            SPEC.replace("count = 8", "count = 0"),
            "robots.count: Input should be greater than or equal to 1",
        ),
        (SPEC.replace('"s-cpvm"', '"s-cpv"'), "unknown program 's-cpv'; did you mean 's-cpvm'?"),
    ],
)
def test_a_bad_spec_is_one_line_and_exit_2(tmp_path, capsys, text, message):
    spec = write_spec(tmp_path, text=text)
    code = main(["trial", "run", str(spec), "--backend", "sim", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert err.startswith("kilostation trial run: error: ") and message in err


def test_options_that_do_not_fit_the_backend_are_refused(tmp_path, capsys):
    spec = str(write_spec(tmp_path))
    out = str(tmp_path / "o")
    assert main(["trial", "run", spec, "--backend", "sim", "--out", out, "--port", "/dev/x"]) == 2
    assert "--port cannot be used with the sim backend" in capsys.readouterr().err
    assert main(["trial", "run", spec, "--backend", "real", "--out", out]) == 2
    assert "the real backend needs --camera (or --lab)" in capsys.readouterr().err
    assert main(["trial", "run", spec, "--backend", "simm", "--out", out]) == 2
    assert "unknown backend 'simm'; did you mean 'sim'?" in capsys.readouterr().err


def test_the_runner_stops_when_asked_and_keeps_what_it_recorded(tmp_path):
    from sim_backend.world.config import WorldConfig
    from station.backend.sim import SimBackend
    from station.procedures.trials.runner import run_trial
    from station.procedures.trials.spec import load_trial_spec

    spec = load_trial_spec(write_spec(tmp_path, 60.0))
    seen: list[float] = []
    notes: list[str] = []
    with SimBackend(WorldConfig(robots=8, seed=7), notify=notes.append) as backend:
        result = run_trial(
            backend, spec, tmp_path / "out", stop=lambda: len(seen) >= 20, progress=seen.append
        )
        assert set(backend.live.swarm.state.tolist()) == {1}  # IDLE: paused by the safe stop
    assert result.interrupted and "interrupted (Ctrl-C) during the observation" in result.error
    assert any(note.startswith("safe stop (interrupted)") for note in notes)
    trajectory = pd.read_parquet(tmp_path / "out" / "trajectory.parquet")
    assert trajectory["t_s"].nunique() == 20 == result.samples
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["samples"] == 20


@pytest.mark.slow
def test_ctrl_c_pauses_keeps_the_data_and_exits_130(tmp_path):
    """A paced sim trial (real time) interrupted by SIGINT, as a user's Ctrl-C."""
    script = Path(sys.executable).with_name("kilostation")
    out = tmp_path / "out"
    spec = write_spec(tmp_path, 600.0)
    process = subprocess.Popen(
        [str(script), "trial", "run", str(spec), "--backend", "sim", "--out", str(out),
         "--time-scale", "1"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    deadline = time.monotonic() + 120
    while not (out / "trajectory.segments").exists() and time.monotonic() < deadline:
        time.sleep(0.2)
    time.sleep(3.0)  # a few lab seconds of the trial (paced: one per wall second)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130, err
    assert "safe stop (interrupted)" in err and "interrupted; kept" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["samples"] > 5
    trajectory = pd.read_parquet(out / "trajectory.parquet")
    assert trajectory["t_s"].nunique() == summary["samples"]


def test_a_tracked_sim_trial_also_writes_the_tracker_s_states(tmp_path):
    out = tmp_path / "out"
    spec = str(write_spec(tmp_path, 4.0))
    assert main(["trial", "run", spec, "--backend", "sim", "--tracked", "--out", str(out)]) == 0
    trajectory = pd.read_parquet(out / "trajectory.parquet")
    assert list(trajectory.columns) == [*COLUMNS, "light", "track"]
    assert set(trajectory["track"]) <= {1, 2} and (trajectory["track"] == 1).mean() > 0.9
    summary = json.loads((out / "summary.json").read_text())
    assert summary["state_names"][-1] == "success"  # state: the program's, track: the tracker's

"""C programs through the CLI: `sim run --program` and `swarm-study --program`."""

from __future__ import annotations

import json

import pandas as pd

from sim_backend.controllers.pvm import STATE_NAMES
from sim_backend.native.thesis import rgb
from sim_backend.programs.builds import FIRMWARE
from station.apps.cli import main

SMALL = ["--robots", "8", "--duration", "10", "--seed", "3"]


def test_sim_run_runs_a_thesis_controllers_c_source(tmp_path, capsys):
    out = tmp_path / "c"
    assert (
        main(["sim", "run", "--program", str(FIRMWARE / "cs_cpvm.c"), "--out", str(out), *SMALL])
        == 0
    )
    summary = json.loads((out / "summary.json").read_text())
    assert summary["program"] == "cs_cpvm.c" and summary["robots"] == 8
    states = pd.read_parquet(out / "trajectory.parquet")["state"]
    assert set(states) <= set(range(len(STATE_NAMES)))
    assert len(set(states)) > 1, "the robots search: forward and turning"


def test_sim_run_runs_a_registered_c_program_by_name(tmp_path):
    out = tmp_path / "hello"
    assert main(["sim", "run", "--program", "hello", "--out", str(out), *SMALL]) == 0
    trajectory = pd.read_parquet(out / "trajectory.parquet")
    assert set(trajectory["state"]) <= {0, rgb(0, 1, 0), rgb(0, 0, 1)}  # its LED colours
    moved = trajectory.groupby("uid")[["x_mm", "y_mm"]].agg(lambda v: v.max() - v.min())
    assert (moved.max(axis=1) > 5).all(), "every robot drives"


def test_sim_run_refuses_a_missing_c_file_and_two_programs(tmp_path, capsys):
    assert main(["sim", "run", "--program", str(tmp_path / "none.c"), "--out", str(tmp_path)]) == 2
    assert "no C program at" in capsys.readouterr().err
    args = ["sim", "run", "--program", "hello", "--algorithm", "pvm", "--out", str(tmp_path)]
    assert main(args) == 2
    assert "choose one" in capsys.readouterr().err


def test_swarm_study_takes_c_programs_beside_the_algorithms(tmp_path):
    out = tmp_path / "study"
    args = [
        "swarm-study", "--out", str(out), "--algorithms", "cs-cpvm",
        "--program", str(FIRMWARE / "cs_cpvm.c"), "--program", str(FIRMWARE / "hello.c"),
        "--conditions", "0:1", "--robots", "10", "--runs", "2", "--duration", "30",
    ]  # fmt: skip
    assert main(args) == 0
    summary = pd.read_csv(out / "summary.csv")
    assert list(summary["algorithm"]) == ["cs-cpvm", "cs_cpvm.c", "hello.c"]
    runs = pd.read_parquet(out / "runs.parquet")
    assert runs.groupby("algorithm").size().to_dict() == {
        "cs-cpvm": 20, "cs_cpvm.c": 20, "hello.c": 20
    }  # fmt: skip
    assert not runs.loc[runs["algorithm"] == "hello.c", "success"].any(), "hello declares none"


def test_swarm_study_refuses_what_is_not_a_c_file(tmp_path, capsys):
    other = tmp_path / "walk.txt"
    other.write_text("")
    assert main(["swarm-study", "--out", str(tmp_path), "--program", str(other)]) == 2
    assert "is not a C program file" in capsys.readouterr().err

"""kilostation swarm-study and sim run, end to end through the CLI."""

import os
import pty
import re
import select
import signal
import subprocess
import sys
import termios
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sim_backend.study.config import Condition, StudyConfig
from sim_backend.study.output import write_outputs
from sim_backend.study.runner import run_study
from sim_backend.study.summary import SUMMARY_COLUMNS
from station.apps.cli import main
from station.procedures.recording import read_entities, recording_ids

QUICK_SMALL = ["--robots", "12", "--runs", "2", "--duration", "20"]


def test_swarm_study_quick_writes_every_output(tmp_path, capsys):
    out = tmp_path / "study"
    assert main(["swarm-study", "--out", str(out), "--quick", "--robots", "15"]) == 0
    summary = pd.read_csv(out / "summary.csv")
    assert list(summary.columns) == SUMMARY_COLUMNS
    assert len(summary) == 16  # the thesis's 4 algorithms x 4 headline conditions
    assert set(summary["algorithm"]) == {"pvm", "cpvm", "s-cpvm", "cs-cpvm"}
    assert (summary["runs"] == 4).all() and (summary["robots"] == 15).all()
    runs = pd.read_parquet(out / "runs.parquet")
    assert len(runs) == 16 * 4 * 15
    assert {"x_mm", "y_mm", "theta_rad", "success", "success_t_s", "nearest_min"} <= set(
        runs.columns
    )
    samples = pd.read_parquet(out / "samples.parquet")
    assert (
        samples.groupby(["algorithm", "distance_noise", "msg_success", "run"]).size().eq(101).all()
    )
    assert (
        summary["successes"]
        == runs.groupby(["algorithm", "distance_noise", "msg_success"], sort=False)["success"]
        .sum()
        .to_numpy()
    ).all()
    assert "| algorithm |" in (out / "summary.md").read_text()
    assert (out / "figures" / "convergence_parabolic.png").stat().st_size > 10_000
    assert not (out / "figures" / "minima_rastrigin.png").exists()


def test_swarm_study_rastrigin_draws_the_minima_chart(tmp_path):
    out = tmp_path / "r"
    args = [
        "swarm-study",
        "--out",
        str(out),
        "--field",
        "rastrigin",
        "--algorithms",
        "s-cpvm",
        "--conditions",
        "0:1",
        *QUICK_SMALL,
    ]
    assert main(args) == 0
    runs = pd.read_parquet(out / "runs.parquet")
    assert runs["nearest_min"].between(0, 8).all()
    assert (out / "figures" / "minima_rastrigin.png").exists() and (
        out / "figures" / "convergence_rastrigin.png"
    ).exists()


def test_swarm_study_bad_options_are_one_line_errors(tmp_path, capsys):
    assert main(["swarm-study", "--out", str(tmp_path), "--algorithms", "scpvm"]) == 2
    err = capsys.readouterr().err.strip()
    assert (
        err
        == "kilostation swarm-study: error: --algorithms: unknown algorithm 'scpvm' (did you mean 's-cpvm'?)"
    )
    with pytest.raises(SystemExit, match="2"):
        main(["swarm-study", "--out", str(tmp_path), "--conditions", "10-0.8"])
    assert "--conditions: '10-0.8' is not NOISE_MM:MSG_SUCCESS" in capsys.readouterr().err
    with pytest.raises(SystemExit, match="2"):
        main(["swarm-study", "--out", str(tmp_path), "--conditions", "0:1.5"])
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def stop_after(calls: list, count: int):
    """A stop request that turns true once ``progress`` was called ``count`` times."""
    return lambda: len(calls) >= count


def test_an_interrupted_study_keeps_the_finished_chunks():
    study = StudyConfig(algorithms=("cpvm", "pvm"), runs=4, robots=8, duration_s=5, chunk_runs=2)
    calls = []  # 4 conditions; 101 samples: 100 progress calls a chunk
    result = run_study(study, calls.append, stop=stop_after(calls, 150))  # within chunk 2
    assert not result.complete and (result.runs_finished, result.runs_total) == (2, 32)
    assert result.runs["run"].nunique() == 2 and set(result.runs["algorithm"]) == {"cpvm"}
    assert run_study(study, calls.append, stop=lambda: True) is None


def test_an_interrupted_study_writes_figures_and_says_so(tmp_path):
    """pvm finished the ideal condition but not the worst: its panel draws what finished."""
    study = StudyConfig(
        algorithms=("cpvm", "pvm"),
        conditions=(
            Condition(distance_noise=0, msg_success=1.0),
            Condition(distance_noise=10, msg_success=0.8),
        ),
        runs=2,
        robots=6,
        duration_s=4,
    )
    calls = []
    result = run_study(study, calls.append, stop=stop_after(calls, 350))  # within chunk 4
    assert result.runs.groupby("algorithm")["msg_success"].nunique().to_dict() == {
        "cpvm": 2,
        "pvm": 1,
    }
    stale = tmp_path / "figures" / "minima_rastrigin.png"  # left by an earlier Rastrigin study
    stale.parent.mkdir()
    stale.write_bytes(b"old")
    written = write_outputs(result, study, tmp_path)
    assert (tmp_path / "figures" / "convergence_parabolic.png").stat().st_size > 10_000
    assert not stale.exists() and all(path.exists() for path in written)
    markdown = (tmp_path / "summary.md").read_text()
    assert "**Interrupted**: 6 of 8 runs finished" in markdown
    assert len(pd.read_csv(tmp_path / "summary.csv")) == 3


def test_ctrl_c_during_swarm_study_keeps_the_finished_runs(tmp_path):
    """A real SIGINT once the first of four chunks finished: exit 130, what finished written."""
    script = Path(sys.executable).with_name("kilostation")
    out = tmp_path / "study"
    argv = [
        str(script),
        "swarm-study",
        "--out",
        str(out),
        "--algorithms",
        "pvm,cpvm",
        "--conditions",
        "0:1,10:0.8",
        "--robots",
        "12",
        "--runs",
        "2",
        "--duration",
        "3000",
    ]
    primary, secondary = pty.openpty()  # a terminal with a width, so the progress bar is drawn
    termios.tcsetwinsize(secondary, (24, 120))
    process = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=secondary)
    os.close(secondary)
    seen = b""
    try:
        while not any(int(p) > 26 for p in re.findall(rb"(\d+)%\|", seen)):
            ready, _, _ = select.select([primary], [], [], 120)
            assert ready, seen.decode(errors="replace")
            seen += os.read(primary, 4096)
        process.send_signal(signal.SIGINT)
        while True:
            ready, _, _ = select.select([primary], [], [], 60)
            chunk = os.read(primary, 4096) if ready else b""
            if not chunk:
                break
            seen += chunk
    except OSError:  # the terminal closes (EIO) once the study has exited
        pass
    finally:
        os.close(primary)
        out_text = process.stdout.read().decode()
        process.wait(timeout=60)
    err = seen.decode(errors="replace")
    assert process.returncode == 130, err
    assert "interrupt: writing the runs finished so far" in err and "Traceback" not in err, err
    kept = re.search(r"interrupted; kept (\d+) of 8 runs", err)
    assert kept and 2 <= int(kept.group(1)) < 8, err
    assert f"**Interrupted**: {kept.group(1)} of 8 runs" in (out / "summary.md").read_text()
    runs = pd.read_parquet(out / "runs.parquet")
    assert runs.groupby(["algorithm", "distance_noise", "msg_success"])[
        "run"
    ].nunique().sum() == int(kept.group(1))
    assert (out / "figures" / "convergence_parabolic.png").is_file() and "wrote" in out_text


def test_sim_run_writes_trajectory_and_recording(tmp_path):
    out = tmp_path / "trial"
    assert (
        main(
            [
                "sim",
                "run",
                "--out",
                str(out),
                "--robots",
                "10",
                "--duration",
                "10",
                "--sample-every",
                "31",
                "--seed",
                "3",
            ]
        )
        == 0
    )
    trajectory = pd.read_parquet(out / "trajectory.parquet")
    assert list(trajectory.columns) == [
        "run",
        "t_s",
        "tick",
        "uid",
        "x_mm",
        "y_mm",
        "theta_rad",
        "state",
        "light",
    ]
    assert sorted(trajectory["tick"].unique()) == list(range(0, 311, 31))
    assert trajectory.groupby("tick").size().eq(10).all()
    entities = read_entities(out / "trial.rrd", content="/sim/**")
    assert {
        "/sim/arena",
        "/sim/arena/field",
        "/sim/arena/robots",
        "/sim/arena/trails",
        "/sim/best_light",
    } <= set(entities)
    robots = entities["/sim/arena/robots"]
    assert robots.num_rows == 11 and entities["/sim/best_light"].num_rows == 10
    last = np.array(robots.column("Points2D:positions").to_pylist()[-1])
    final = trajectory[trajectory["tick"] == 310].sort_values("uid")
    assert np.allclose(last, np.column_stack([final["x_mm"], -final["y_mm"]]), atol=1e-3)
    labels = robots.column("Points2D:labels").to_pylist()[-1]
    assert labels == [str(u) for u in range(10)]
    classes = robots.column("Points2D:class_ids").to_pylist()[-1]
    assert classes == final["state"].tolist()
    best = entities["/sim/best_light"].column("Scalars:scalars").to_pylist()
    assert np.allclose(
        np.ravel(best), trajectory[trajectory["tick"] > 0].groupby("tick")["light"].min().to_numpy()
    )
    image = entities["/sim/arena/field"]
    assert "Image:buffer" in image.column_names
    assert recording_ids(out / "trial.rrd") == [("kilostation", "sim-s-cpvm-seed3")]


def test_sim_run_from_a_kilombo_file_and_errors(tmp_path, capsys):
    path = tmp_path / "kilombo.json"
    path.write_text('{"nBots": 6, "simulationTime": 2, "GUI": 0}')
    assert main(["sim", "run", "--out", str(tmp_path / "k"), "--kilombo", str(path)]) == 0
    trajectory = pd.read_parquet(tmp_path / "k" / "trajectory.parquet")
    assert trajectory["uid"].nunique() == 6 and trajectory["tick"].max() == 62
    path.write_text('{"nBots": 6, "speeed": 2}')
    assert main(["sim", "run", "--out", str(tmp_path / "k2"), "--kilombo", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert (
        err.startswith("kilostation sim run: error: ")
        and "unknown key 'speeed' (did you mean 'speed'?)" in err
    )
    assert (
        main(
            [
                "sim",
                "run",
                "--out",
                str(tmp_path / "k3"),
                "--kilombo",
                str(tmp_path / "absent.json"),
            ]
        )
        == 2
    )
    assert "absent.json" in capsys.readouterr().err


@pytest.mark.slow
def test_console_script_runs_sim_run(tmp_path):
    script = Path(sys.executable).with_name("kilostation")
    out = tmp_path / "cli"
    done = subprocess.run(
        [
            str(script),
            "sim",
            "run",
            "--out",
            str(out),
            "--robots",
            "5",
            "--duration",
            "3",
            "--algorithm",
            "cpvm",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert "sim run: cpvm, 5 robots" in done.stdout
    assert (out / "trajectory.parquet").exists() and (out / "trial.rrd").exists()
    bad = subprocess.run(
        [str(script), "sim", "run", "--out", str(out), "--robots", "0"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert (
        bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "robots" in bad.stderr
    )


def test_sim_run_with_a_world_file_and_an_image_light_map(tmp_path):
    import cv2

    light_map = np.zeros((89, 111), np.uint8)
    light_map[:, 55:] = 200  # the right half bright
    cv2.imwrite(str(tmp_path / "map.png"), light_map)
    world = tmp_path / "world.toml"
    # a relative image path is taken relative to the world file's folder, not the working one
    world.write_text('robots = 8\nseed = 2\n[light]\nfield = "image"\nimage_path = "map.png"\n')
    out = tmp_path / "img"
    assert (
        main(
            [
                "sim",
                "run",
                "--out",
                str(out),
                "--world",
                str(world),
                "--duration",
                "1",
                "--sample-every",
                "31",
            ]
        )
        == 0
    )
    trajectory = pd.read_parquet(out / "trajectory.parquet")
    assert (
        trajectory.query("tick == 0")["light"] == -1
    ).all()  # nothing read before the first tick
    first = trajectory.query("tick == 31")
    expected = np.where(first["x_mm"] > 2, int(200 * 1023 / 255), 0)
    near_edge = np.abs(first["x_mm"]) < 12
    assert (first["light"].to_numpy()[~near_edge] == expected[~near_edge]).all()


def test_swarm_study_runs_in_a_kilombo_users_world_and_options_win(tmp_path):
    import json

    path = tmp_path / "kilombo.json"
    path.write_text(
        json.dumps(
            {
                "nBots": 7,
                "randSeed": 5,
                "simulationTime": 6,
                "timeStep": 0.05,
                "distanceNoise": 5,
                "msgSuccessRate": 0.9,
                "commsRadius": 80,
                "GUI": 0,
            }
        )
    )
    out = tmp_path / "k"
    assert main(["swarm-study", "--out", str(out), "--kilombo", str(path), "--algorithms", "pvm", "--runs", "2"]) == 0  # fmt: skip
    study = json.loads((out / "study.json").read_text())
    assert (study["robots"], study["seed"], study["duration_s"]) == (7, 5, 6.0)
    assert study["conditions"] == [{"distance_noise": 5.0, "msg_success": 0.9}]
    world = study["world"]
    assert (world["rules"], world["time_step_s"], world["comms"]["radius_mm"]) == (
        "kilombo",
        0.05,
        80.0,
    )
    summary = pd.read_csv(out / "summary.csv")
    assert summary[["robots", "runs", "distance_noise", "msg_success"]].values.tolist() == [
        [7, 2, 5.0, 0.9]
    ]
    out2 = tmp_path / "k2"
    args = ["swarm-study", "--out", str(out2), "--kilombo", str(path), "--algorithms", "pvm", "--runs", "1"]  # fmt: skip
    assert main([*args, "--robots", "4", "--duration", "4", "--conditions", "0:1", "--preset", "thesis"]) == 0  # fmt: skip
    study = json.loads((out2 / "study.json").read_text())
    assert (study["robots"], study["duration_s"], study["world"]["rules"]) == (4, 4.0, "station")
    assert study["conditions"] == [{"distance_noise": 0.0, "msg_success": 1.0}]
    assert study["world"]["time_step_s"] is None  # a file's timeStep is Kilombo's rule only


def test_swarm_study_preset_kilombo_and_a_world_file(tmp_path):
    import json

    world = tmp_path / "world.toml"
    world.write_text("robots = 6\nseed = 2\n[comms]\nmsg_success = 0.7\n")
    out = tmp_path / "w"
    assert main(["swarm-study", "--out", str(out), "--world", str(world), "--preset", "kilombo", "--algorithms", "cpvm", "--runs", "1", "--duration", "4"]) == 0  # fmt: skip
    study = json.loads((out / "study.json").read_text())
    assert (study["robots"], study["world"]["rules"]) == (6, "kilombo")
    assert study["conditions"] == [{"distance_noise": 0.0, "msg_success": 0.7}]


def test_swarm_study_sensitivity_writes_its_table(tmp_path):
    out = tmp_path / "s"
    args = ["swarm-study", "--out", str(out), "--sensitivity", "--algorithms", "pvm,s-cpvm"]
    assert main([*args, "--conditions", "0:1,10:0.8", *QUICK_SMALL]) == 0
    table = pd.read_csv(out / "sensitivity.csv")
    variants = list(dict.fromkeys(table["variant"]))
    assert variants == [
        "baseline",
        "motors",
        "contacts",
        "walls",
        "time_step_s",
        "period_ticks",
        "distance_estimate",
        "delivery",
        "transmitters",
        "comm_model",
        "count",
        "kilombo",
    ]
    # per variant: 2 algorithms x (2 conditions + pooled)
    assert table.groupby("variant").size().eq(6).all()
    pooled = table[table["condition"] == "all"]
    base = pooled[pooled["variant"] == "baseline"].set_index("algorithm")
    assert (base["change_pct"] == 0).all()
    for _, rows in pooled.groupby("variant"):
        rows = rows.set_index("algorithm")
        assert np.allclose(rows["change_pct"], rows["success_pct"] - base["success_pct"])
    assert table["success_pct"].between(0, 100).all() and (table["se_pct"] >= 0).all()
    markdown = (out / "sensitivity.md").read_text()
    assert "| switch | pvm % (change) | s-cpvm % (change) |" in markdown
    assert markdown.count("\n| ") == 13  # header and 12 variants
    for name in ("baseline", "kilombo", "transmitters"):
        summary = pd.read_csv(out / "variants" / name / "summary.csv")
        assert list(summary.columns) == SUMMARY_COLUMNS and len(summary) == 4


def test_sim_run_takes_kilombos_rules_for_a_kilombo_file_unless_a_preset_says(tmp_path):
    from station.apps.worlds import base_world

    path = tmp_path / "kilombo.json"
    path.write_text('{"nBots": 6, "timeStep": 0.04}')
    world, _, _ = base_world(None, str(path), None)
    assert (world.rules, world.time_step_s) == ("kilombo", 0.04)
    world, _, _ = base_world(None, str(path), "kilobot")
    assert (world.rules, world.motion.preset, world.time_step_s) == ("station", "kilobot", None)
    world, _, _ = base_world(None, None, "kilombo")
    assert world.rules == "kilombo"


def test_ctrl_c_during_sim_run_keeps_the_trajectory_so_far(tmp_path, capsys):
    """SIGINT once the recording is open: exit 130, the samples so far in both files."""
    out = tmp_path / "long"

    def interrupt_once_started() -> None:
        while not (out / "trial.rrd").exists():
            time.sleep(0.05)
        time.sleep(0.5)
        os.kill(os.getpid(), signal.SIGINT)

    sender = threading.Thread(target=interrupt_once_started)
    sender.start()
    argv = ["sim", "run", "--out", str(out), "--robots", "10", "--duration", "100000"]
    status = main([*argv, "--sample-every", "31"])
    sender.join()
    err = capsys.readouterr().err
    assert status == 130, err
    assert "interrupt: pausing the robots and keeping what was recorded" in err
    assert re.search(r"kilostation sim run: interrupted; kept \d+ samples", err)
    trajectory = pd.read_parquet(out / "trajectory.parquet")
    ticks = sorted(trajectory["tick"].unique())
    assert len(ticks) >= 2 and ticks[-1] < 3_100_000 and ticks == list(range(0, ticks[-1] + 1, 31))
    robots = read_entities(out / "trial.rrd", content="/sim/**")["/sim/arena/robots"]
    assert robots.num_rows == len(ticks)

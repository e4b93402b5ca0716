"""``kilostation pso-study`` end to end: files written and read back, and clear errors."""

import json
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import matplotlib.image
import pandas as pd
import pytest

from station.apps.cli import main

SPEC_COLUMNS = [
    "function",
    "algorithm",
    "noise",
    "acc_max",
    "acc_mean",
    "acc_min",
    "consistency",
    "acc_std",
    "success_radius",
    "success_diameter",
]


@pytest.fixture(scope="module")
def quick_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("quick")
    assert main(["pso-study", "--out", str(out), "--quick", "--seed", "4"]) == 0
    return out


def test_quick_study_writes_every_output(quick_study):
    runs = pd.read_parquet(quick_study / "runs.parquet")
    assert set(runs["function"]) == {"sphere", "rastrigin", "rosenbrock"}
    assert set(runs["algorithm"]) == {"pso", "npso"}
    assert len(runs) == 3 * 2 * 4 * 10
    for column in ["run", "best_x", "best_y", "accuracy", "distance", "progression"]:
        assert column in runs.columns
    assert len(runs["progression"].iloc[0]) == 31  # --quick: 30 iterations plus the start
    # The final point of the progression is the accuracy of the final best.
    last = runs["progression"].map(lambda p: p[-1])
    assert (last - runs["accuracy"]).abs().max() < 1e-9

    summary = pd.read_csv(quick_study / "summary.csv")
    assert list(summary.columns[:3]) == SPEC_COLUMNS[:3]
    assert set(SPEC_COLUMNS) <= set(summary.columns)
    assert len(summary) == 24
    rastrigin = summary[summary["function"] == "rastrigin"]
    assert rastrigin[["basin", "first_ring", "second_ring"]].notna().all().all()
    assert summary[summary["function"] == "sphere"]["basin"].isna().all()

    markdown = (quick_study / "summary.md").read_text()
    assert "| function | algorithm | noise |" in markdown
    assert markdown.count("\n| rastrigin |") == 8

    for function in ("sphere", "rastrigin", "rosenbrock"):
        image = matplotlib.image.imread(quick_study / "figures" / f"{function}.png")
        assert image.shape[0] > 800 and image.shape[1] > 800  # 4 rows x 2 columns of panels
    config = json.loads((quick_study / "config.json").read_text())
    assert config["seed"] == 4 and config["memory"] == "reevaluate"


def test_options_select_part_of_the_study(tmp_path):
    code = main(
        [
            "pso-study",
            "--out",
            str(tmp_path),
            "--functions",
            "rastrigin",
            "--algorithms",
            "npso",
            "--noise",
            "0,1.5",
            "--runs",
            "6",
            "--iterations",
            "8",
            "--particles",
            "10",
            "--setting",
            "standard",
            "--memory",
            "cache",
            "--inertia",
            "linear",
        ]
    )
    assert code == 0
    runs = pd.read_parquet(tmp_path / "runs.parquet")
    assert sorted(runs["noise"].unique()) == [0.0, 1.5]
    assert set(runs["algorithm"]) == {"npso"} and len(runs) == 12
    assert set(runs["memory"]) == {"cache"} and set(runs["setting"]) == {"standard"}
    assert (runs["best_x"].abs() <= 5.12).all()
    assert [p.name for p in (tmp_path / "figures").iterdir()] == ["rastrigin.png"]


def test_config_file_and_its_errors(tmp_path):
    good = tmp_path / "study.toml"
    good.write_text(
        'functions = ["sphere"]\nalgorithms = ["pso"]\nruns = 3\niterations = 5\n'
        "particles = 8\n[noise]\nsphere = [0.0, 0.25]\n"
    )
    assert main(["pso-study", "--out", str(tmp_path / "a"), "--config", str(good)]) == 0
    assert len(pd.read_parquet(tmp_path / "a" / "runs.parquet")) == 6

    bad = tmp_path / "bad.toml"
    bad.write_text("runs = 3\nparticels = 8\n")
    assert main(["pso-study", "--out", str(tmp_path / "b"), "--config", str(bad)]) == 2
    broken = tmp_path / "broken.toml"
    broken.write_text("runs = = 3\n")
    assert main(["pso-study", "--out", str(tmp_path / "c"), "--config", str(broken)]) == 2


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--functions", "rastrign"], "did you mean 'rastrigin'"),
        (["--algorithms", "gpso"], "--algorithms: unknown name 'gpso'"),
        (
            ["--noise", "0,-0.5"],
            "argument --noise: must be comma-separated numbers, each a number >= 0",
        ),
        (["--noise", "low"], "argument --noise: must be comma-separated numbers"),
        (["--runs", "0"], "argument --runs: must be an integer >= 1, got '0'"),
        (["--setting", "lab"], "invalid choice: 'lab'"),
        (["--config", "absent.toml"], "absent.toml: No such file"),
        (["--workers", "0"], "argument --workers: must be an integer >= 1"),
    ],
)
def test_bad_options_give_one_clear_line(tmp_path, capsys, options, message):
    code = run_cli(["pso-study", "--out", str(tmp_path), "--quick", *options])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert message in err
    assert len(err.splitlines()) == 1
    assert err.startswith("kilostation pso-study: error:")
    assert not (tmp_path / "runs.parquet").exists()


def run_cli(argv):
    """The exit status of the CLI, whether it returns it or argparse exits with it."""
    try:
        return main(argv)
    except SystemExit as exit_:
        return exit_.code


def test_unknown_key_in_config_is_named(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("particels = 8\n")
    assert main(["pso-study", "--out", str(tmp_path), "--config", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "particels" in err and str(bad) in err


def test_console_script_runs_and_reports_where_outputs_are(tmp_path):
    script = Path(sys.executable).with_name("kilostation")
    command = [str(script)] if script.exists() else [shutil.which("kilostation") or "kilostation"]
    result = subprocess.run(
        [*command, "pso-study", "--out", str(tmp_path), "--quick", "--functions", "sphere"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    assert str(tmp_path / "summary.csv") in result.stdout
    assert "run/s" in result.stderr  # the progress bar with its rate
    usage = subprocess.run([*command, "pso-study"], capture_output=True, text=True, check=False)
    assert usage.returncode == 2
    assert usage.stderr.strip().splitlines() == [
        "kilostation pso-study: error: the following arguments are required: --out"
    ]


@pytest.mark.parametrize("workers", ["1", "2"])
def test_ctrl_c_keeps_the_finished_runs(tmp_path, workers):
    """Interrupt a long study once its progress bar shows finished runs: they are written."""
    script = Path(sys.executable).with_name("kilostation")
    stale = tmp_path / "figures" / "sphere.png"  # an earlier study's chart in the same folder
    stale.parent.mkdir()
    stale.write_bytes(b"old")
    process = subprocess.Popen(
        [
            str(script),
            "pso-study",
            "--out",
            str(tmp_path),
            "--functions",
            "rastrigin",
            "--algorithms",
            "npso",
            "--iterations",
            "3000",
            "--runs",
            "40",
            "--workers",
            workers,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    stderr = bytearray()

    def collect() -> None:
        while chunk := process.stderr.read1(4096):
            stderr.extend(chunk)

    reader = threading.Thread(target=collect)
    reader.start()
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline and not re.search(rb"\| +[1-9]\d*/160", bytes(stderr)):
        time.sleep(0.1)
    process.send_signal(signal.SIGINT)
    out = process.stdout.read().decode()
    process.wait(timeout=120)
    reader.join(timeout=10)
    err = stderr.decode()
    assert process.returncode == 130, err
    assert "interrupted: kept" in out
    runs = pd.read_parquet(tmp_path / "runs.parquet")
    assert 0 < len(runs) < 160
    assert len(pd.read_csv(tmp_path / "summary.csv")) >= 1
    assert "Traceback" not in err
    assert "interrupt: writing the runs finished so far" in err
    markdown = (tmp_path / "summary.md").read_text()
    assert f"**Interrupted**: {len(runs)} of 160 runs finished" in markdown
    assert not stale.exists() and (tmp_path / "figures" / "rastrigin.png").is_file()

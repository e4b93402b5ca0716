"""trial fit: on a virtual lab whose hidden truths the test knows, the fitted light noise, share
heard and distance noise hold the truths in their 90% intervals and the match after the fit
agrees where the preset's disagreed; ``trial match FIT/trial.toml --real-from DIR`` redoes the
fitted match; the fit is a pure function of its inputs and seed; bad input is one line before
any work."""

from __future__ import annotations

import contextlib
import io
import json
import os

import numpy as np
import pytest

from calibration.profiles import save_section
from sim_backend.programs import load_registry
from sim_backend.virtual_lab.lab import LiveLabConfig
from sim_backend.world.config import CommsConfig, LightConfig, WorldConfig
from station.apps.cli import main
from station.apps.commands.demo import matched_lab_trial
from station.procedures.fitting.fit import fit_real_run
from station.procedures.trials.matched import read_kept_run
from station.procedures.trials.spec import trial_spec_from_dict
from tests.station.procedures.test_ensemble_profiles import measured

pytestmark = pytest.mark.usefixtures("warm_kernels")

TRUTHS = {"light_noise_sd": 4.0, "msg_success": 0.7, "distance_noise_mm": 5.0}
SPEC = {"program": "cs-cpvm", "duration_s": 30.0, "sample_hz": 4, "seed": 4}
ROBOTS = 6
BUDGET = 320


def run_main(argv: list[str]) -> tuple[int, str]:
    """The CLI in this process; its exit status and what it printed."""
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        status = main(argv)
    return status, printed.getvalue()


def lab_config() -> LiveLabConfig:
    """A lab with the plain world's robots (no drawn truths) and the sensor noise, losses and
    distance noise the test knows (the spec's preset has none)."""
    world = WorldConfig(
        light=LightConfig(noise_sd=TRUTHS["light_noise_sd"]),
        comms=CommsConfig(
            msg_success=TRUTHS["msg_success"], distance_noise_mm=TRUTHS["distance_noise_mm"]
        ),
    )
    return LiveLabConfig(robots=ROBOTS, time_scale=4.0, seed=4, truths=False, world=world)


@pytest.fixture(scope="module")
def lab_run(tmp_path_factory):
    """A real run of CS-CPVM on that lab (30 lab s at 4x, kept with a 2-run match) and its spec."""
    folder = tmp_path_factory.mktemp("fit")
    spec = trial_spec_from_dict({**SPEC, "robots": {"count": ROBOTS}})
    assert matched_lab_trial(lab_config(), spec, folder / "lab", 2, "test") == 0
    path = folder / "trial.toml"
    path.write_text(
        "\n".join(f"{k} = {json.dumps(v)}" for k, v in SPEC.items())
        + f"\n[robots]\ncount = {ROBOTS}\n"
    )
    return path, folder / "lab"


@pytest.mark.skipif(
    not os.environ.get("KILOSTATION_LAB_DAY"),
    reason="the fit's known-answer run on a live virtual lab varies with the machine's timing, "
    "and three 90% intervals all hold their truths about three runs in four: make lab-day runs it",
)
def test_the_fit_holds_the_labs_truths_and_its_match_agrees_where_the_presets_did_not(
    lab_run, tmp_path
):
    spec, lab = lab_run
    out = tmp_path / "fit"
    argv = ["trial", "fit", str(spec), "--real-from", str(lab), "--out", str(out)]
    status, printed = run_main([*argv, "--budget", str(BUDGET), "--runs", "12"])
    assert status == 0, printed
    data = json.loads((out / "fit.json").read_text())
    for parameter in data["parameters"]:
        low, high = parameter["interval_90"]
        assert low <= TRUTHS[parameter["name"]] <= high, parameter
        assert (
            parameter["prior"]["kind"] == "uniform" and "sequential ABC" in parameter["fitted_by"]
        )
    assert data["headlines"]["preset"] == "disagree", data["headlines"]
    assert data["headlines"]["fitted"] == "agree", data["headlines"]
    assert data["headlines"]["calibrated"] is None
    fitted = json.loads((out / "match" / "match.json").read_text())
    assumed = {robot["uid"]: robot for robot in fitted["motion"]["robots"]}
    pivots = 0
    for robot in data["robot_motion"]:  # the fitted simulator moves each robot as measured
        for key, side in (("left_deg_s", "left"), ("right_deg_s", "right")):
            if robot[key]["estimate"] is not None:
                pivots += 1
                want = robot[key]["estimate"]
                assert assumed[robot["uid"]][f"{side}_assumed"] == pytest.approx(want, rel=1e-3)
    assert pivots >= ROBOTS // 2, data["robot_motion"]
    assert (out / "figures" / "posterior.png").stat().st_size > 0
    assert "fitted: **agree**" in (out / "report.md").read_text()
    again = tmp_path / "again"
    status, _ = run_main(
        ["trial", "match", str(out / "trial.toml"), "--real-from", str(lab), "--runs", "12",
         "--out", str(again)]
    )  # fmt: skip
    assert status == 0
    redone = json.loads((again / "match.json").read_text())
    assert redone["headline"] == fitted["headline"] == "agree"
    assert redone["envelope"] == fitted["envelope"]


@pytest.fixture(scope="module")
def sim_run(tmp_path_factory):
    """A short kept run from the simulator (3 robots, 12 s) and its spec."""
    folder = tmp_path_factory.mktemp("simrun")
    spec = folder / "trial.toml"
    spec.write_text('program = "cs-cpvm"\nduration_s = 12\nsample_hz = 5\nseed = 3\n'
                    "[robots]\ncount = 3\n")  # fmt: skip
    status, printed = run_main(
        ["trial", "run", str(spec), "--backend", "sim", "--out", str(folder / "run")]
    )
    assert status == 0, printed
    return spec, folder / "run"


def test_the_fit_is_a_pure_function_of_its_inputs_and_seed(sim_run):
    from station.procedures.trials.spec import load_trial_spec

    spec_path, run = sim_run
    spec, registry, real = load_trial_spec(spec_path), load_registry(), read_kept_run(run)
    first, second, other = (
        fit_real_run(spec, real, registry, budget=BUDGET, seed=seed) for seed in (5, 5, 6)
    )
    assert np.array_equal(first.abc.particles, second.abc.particles)
    assert np.array_equal(first.abc.weights, second.abc.weights)
    assert first.fitted_spec == second.fitted_spec
    assert not np.array_equal(first.abc.particles, other.abc.particles)


def test_bad_input_is_one_line_before_any_work(sim_run, tmp_path, capsys):
    spec, run = sim_run
    out = tmp_path / "fit"
    base = ["trial", "fit", str(spec), "--out", str(out)]
    cases = {
        "no real run": ([*base, "--real-from", str(tmp_path)], "no trajectory.parquet"),
        "budget": ([*base, "--real-from", str(run), "--budget", "100"], "--budget 100"),
    }
    lab = tmp_path / "lab"
    save_section(lab, 999, distance=measured(999).distance)
    cases["roster"] = ([*base, "--real-from", str(run), "--profiles", str(lab)], "another roster")
    for name, (argv, said) in cases.items():
        assert main(argv) == 2, name
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and said in err, (name, err)
        assert not out.exists(), name

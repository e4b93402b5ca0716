"""Bad input is one line naming what and where, before any work: files nested too deeply to
parse, sizes that would not fit in memory, controller options and modules that do not exist,
values that are not numbers."""

from __future__ import annotations

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from calibration.errors import CalibrationError
from calibration.profiles import load_profile
from sim_backend.executors.parts import SETTINGS_FILE, PartsError, PartStore
from sim_backend.programs.builds import MANIFEST, FirmwareBuildError, read_manifest
from station.procedures.calibration.session import LabFolder
from station.procedures.trials.ensemble import STATE_NAMES_KEY, EnsembleError, read_state_names
from tests.station.cli_walk import run_cli

DEEP_TOML = "x = " + "[" * 3000 + "]" * 3000 + "\n"
DEEP_JSON = "[" * 100_000 + "]" * 100_000


def one_line(capsys, status: int, *fragments: str) -> str:
    """The single stderr line of a refused command (status 2), holding every fragment."""
    captured = capsys.readouterr()
    assert status == 2, captured.err
    assert captured.err.count("\n") == 1 and "Traceback" not in captured.err, captured.err
    for fragment in fragments:
        assert fragment in captured.err, captured.err
    return captured.err


# -- 2. files nested too deeply: every TOML and JSON reader gives one line -------------------
DEEP_FILES = [
    (["trial", "run", "{file}", "--backend", "sim", "--out", "{out}"], "spec.toml"),
    (["sim", "run", "--world", "{file}", "--out", "{out}"], "world.toml"),
    (["sim", "run", "--kilombo", "{file}", "--out", "{out}"], "kilombo.json"),
    (["swarm-study", "--world", "{file}", "--out", "{out}"], "world.toml"),
    (["pso-study", "--config", "{file}", "--out", "{out}"], "study.toml"),
    (["sweep", "{file}", "--out", "{out}"], "sweep.toml"),
]


@pytest.mark.parametrize(
    ("argv", "name"), DEEP_FILES, ids=[f"{c[0][0]} {c[1]}" for c in DEEP_FILES]
)
def test_a_file_nested_thousands_deep_is_one_line_naming_it(tmp_path, capsys, argv, name):
    """A trial spec of thousands of nested arrays ended in a RecursionError traceback."""
    path = tmp_path / name
    path.write_text(DEEP_JSON if name.endswith(".json") else DEEP_TOML)
    out = tmp_path / "out"
    argv = [a.replace("{file}", str(path)).replace("{out}", str(out)) for a in argv]
    one_line(capsys, run_cli(argv), str(path), "nested too deeply")
    assert not out.exists()


def test_every_json_record_reader_names_a_file_nested_too_deeply(tmp_path):
    """Profiles, lab-folder records, study settings, build manifests and a trajectory's
    state names go through the one JSON reader too."""
    (tmp_path / "1.json").write_text(DEEP_JSON)
    with pytest.raises(CalibrationError, match=r"profile .*1\.json: .*nested too deeply"):
        load_profile(tmp_path / "1.json")
    lab = LabFolder(tmp_path / "lab")
    lab.file("record.json").write_text(DEEP_JSON)
    with pytest.raises(CalibrationError, match=r"record\.json: .*nested too deeply"):
        lab.load("record.json")
    (tmp_path / SETTINGS_FILE).write_text(DEEP_JSON)
    with pytest.raises(PartsError, match=rf"{SETTINGS_FILE}: .*nested too deeply"):
        PartStore.open(tmp_path, {"runs": 1})
    (tmp_path / MANIFEST).write_text(DEEP_JSON)
    with pytest.raises(FirmwareBuildError, match=rf"{MANIFEST}: .*nested too deeply"):
        read_manifest(tmp_path)
    table = pa.table({"t_s": [0.0]}).replace_schema_metadata({STATE_NAMES_KEY: DEEP_JSON})
    pq.write_table(table, tmp_path / "trajectory.parquet")
    with pytest.raises(EnsembleError, match=r"trajectory\.parquet: .*nested too deeply"):
        read_state_names(tmp_path / "trajectory.parquet")


# -- 3. sizes that would not fit in memory: refused before any work, saying how much ---------
HUGE = [
    (["pso-study", "--out", "{out}", "--iterations", "1000000000000"], "pso-study of 100 runs"),
    (["pso-study", "--out", "{out}", "--runs", "10000000000"], "pso-study of 10000000000 runs"),
    (["pso-study", "--out", "{out}", "--particles", "100000000000"], "100000000000 particles"),
    (["swarm-study", "--out", "{out}", "--runs", "100000000000"], "swarm-study of 100000000000"),
    (["sweep", "{spec}", "--out", "{out}"], "sweep"),
    (["demo", "--out", "{out}", "--runs", "100000000000"], "demo of 100000000000 runs x 6"),
    (["demo", "--out", "{out}", "--robots", "1000", "--duration", "1000000"], "demo of 20 runs"),
    (
        [
            "trial",
            "match",
            "{trial}",
            "--real",
            "virtual",
            "--out",
            "{out}",
            "--runs",
            "100000000000",
        ],
        "trial match of 100000000000 runs x 30 robots",
    ),
    (["trial", "match", "{big_trial}", "--real", "virtual", "--out", "{out}"], "x 10000 robots"),
    (
        [
            "trial",
            "match",
            "{trial}",
            "--real-from",
            "{kept}",
            "--out",
            "{out}",
            "--runs",
            "100000000000",
        ],
        "trial match of 100000000000 runs x 3 robots x 4 samples",
    ),
    (
        ["sim", "run", "--out", "{out}", "--robots", "10000", "--duration", "1000000"],
        "sim run of 10000 robots",
    ),
    (
        [
            "sim",
            "run",
            "--out",
            "{out}",
            "--robots",
            "1000",
            "--duration",
            "1000000",
            "--sample-every",
            "1",
        ],
        "sim run of 1000 robots x 31000002 samples",
    ),
]
TRIAL_TEXT = (
    'program = "cs-cpvm"\nduration_s = {duration}\nsample_hz = 100\n[robots]\ncount = {robots}\n'
)


def kept_run(folder):
    """A real run as ``trial run`` keeps it: 3 robots tracked 4 times."""
    folder.mkdir()
    rows = [(t, uid) for t in (0.0, 0.1, 0.2, 0.3) for uid in (1, 2, 3)]
    table = {
        "run": [0] * len(rows),
        "t_s": [t for t, _ in rows],
        "tick": [round(t * 31) for t, _ in rows],
        "uid": [uid for _, uid in rows],
        "x_mm": [100.0 * uid for _, uid in rows],
        "y_mm": [100 * t for t, _ in rows],
        "theta_rad": [0.0] * len(rows),
        "state": [0] * len(rows),
    }
    pq.write_table(pa.table(table), folder / "trajectory.parquet")
    return folder


@pytest.mark.parametrize(
    ("argv", "what"),
    HUGE,
    ids=[" ".join(a for a in c[0] if a[0] != "{" and a != "--out") for c in HUGE],
)
def test_a_study_too_large_for_memory_is_refused_before_any_work(tmp_path, capsys, argv, what):
    """`pso-study --iterations 1000000000000` grew to 17 GB before it failed."""
    spec = tmp_path / "sweep.toml"
    spec.write_text("[study]\nruns = 100000000000\n[grid]\nrobots = [5, 10]\n")
    files = {
        "{spec}": spec,
        "{trial}": tmp_path / "trial.toml",
        "{big_trial}": tmp_path / "big.toml",
    }
    files["{trial}"].write_text(TRIAL_TEXT.format(duration=60, robots=30))
    files["{big_trial}"].write_text(TRIAL_TEXT.format(duration=1000000, robots=10000))
    files["{kept}"] = kept_run(tmp_path / "kept")
    out = files["{out}"] = tmp_path / "out"
    for name, path in files.items():
        argv = [a.replace(name, str(path)) for a in argv]
    one_line(capsys, run_cli(argv), what, "would need about", "TB of memory", "available")
    assert not out.exists()


def test_the_particle_estimate_counts_every_array_a_block_draws():
    """The estimate is the arrays' own sizes (pulls, noise draws, swarm, progression)."""
    import numpy as np

    from sim_backend.pso.config import StudyConfig
    from sim_backend.pso.footprint import block_bytes
    from sim_backend.pso.motion import initial_swarm, random_pulls
    from sim_backend.pso.noise import kernel_draws
    from sim_backend.pso.study import problem_for

    config = StudyConfig(iterations=7, particles=5, functions=("sphere",))
    rng = np.random.default_rng(0)
    x, v = initial_swarm(problem_for(config, "sphere"), 8, 5, rng)
    pulls = random_pulls(8, config.swarm_params(0.1), 2, rng)
    draws = kernel_draws(8, 7, 5, 0.1, rng)
    drawn = pulls.nbytes + draws.nbytes + x.nbytes + v.nbytes
    assert drawn <= block_bytes(config, 8) <= drawn + 4 * x.nbytes + 8 * 8 * (7 + 1)


def test_the_ensemble_estimate_is_within_a_factor_of_what_it_allocates():
    """The matched trial's estimate is the World's and ``run_ensemble``'s own arrays and table."""
    import tracemalloc

    import numpy as np
    import pandas as pd

    from sim_backend.programs import load_registry
    from station.procedures.trials.ensemble import (
        ensemble_world,
        run_ensemble,
        sample_ticks,
        start_poses,
    )
    from station.procedures.trials.footprint import (
        ensemble_footprint,
        ensemble_samples,
        trial_shape,
    )
    from station.procedures.trials.spec import trial_spec_from_dict

    spec = trial_spec_from_dict(
        {"program": "cs-cpvm", "duration_s": 30.0, "sample_hz": 10, "robots": {"count": 10}}
    )
    first = pd.DataFrame(
        {"t_s": 0.0, "uid": np.arange(10), "x_mm": -270.0 + 60 * np.arange(10), "y_mm": 0.0}
    ).assign(theta_rad=0.0)
    start, registry = start_poses(first, spec.arena), load_registry()
    ensemble_world(spec, start, 2, registry).run(1)  # its kernels compiled before measuring
    tracemalloc.start()
    try:
        table = run_ensemble(ensemble_world(spec, start, 20, registry), 30.0, sample_ticks(spec))
        allocated = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    shape = trial_shape(spec)
    samples = ensemble_samples(30.0, sample_ticks(spec))
    assert len(table) == 20 * samples * 10
    estimate = ensemble_footprint(20, 10, samples, shape.robot_bytes).total
    assert allocated <= estimate <= 2 * allocated


# -- 5. NaN is "not a number", not a bound it fails ------------------------------------------
NAN_CASES = [
    ("spec.toml", 'program = "cpvm"\nduration_s = nan\n[robots]\ncount = 3\n', "duration_s"),
    ("world.toml", "robots = 5\n[comms]\nmsg_success = nan\n", "comms.msg_success"),
]


@pytest.mark.parametrize(("name", "text", "key"), NAN_CASES, ids=[c[0] for c in NAN_CASES])
def test_a_nan_in_a_file_is_named_as_not_a_number(tmp_path, capsys, name, text, key):
    """`duration_s = nan` (valid TOML) got "Input should be less than or equal to 1000000"."""
    path = tmp_path / name
    path.write_text(text)
    out = tmp_path / "out"
    if name == "spec.toml":
        argv = ["trial", "run", str(path), "--backend", "sim", "--out", str(out)]
    else:
        argv = ["sim", "run", "--world", str(path), "--out", str(out)]
    err = one_line(capsys, run_cli(argv), str(path), f"{key}: is not a number")
    assert "less than" not in err and "finite" not in err
    assert not out.exists()


def test_a_nan_option_is_named_as_not_a_number(tmp_path, capsys):
    status = run_cli(["sim", "run", "--out", str(tmp_path / "o"), "--duration", "nan"])
    one_line(capsys, status, "argument --duration: must be", "got 'nan', which is not a number")


# -- 4. controller options and modules checked when the spec and program files are read -------
def test_a_controller_option_the_controller_does_not_take_is_refused_first(tmp_path, capsys):
    """It was refused mid-upload, after the output folder was written, in 8 lines."""
    spec = tmp_path / "spec.toml"
    spec.write_text(
        'program = "cpvm"\nduration_s = 5\n[robots]\ncount = 3\n'
        '[sim]\ncontroller = { bogus = 1, classify = "step" }\n'
    )
    out = tmp_path / "out"
    status = run_cli(["trial", "run", str(spec), "--backend", "sim", "--out", str(out)])
    one_line(capsys, status, "[sim.controller]", "bogus: Extra inputs are not permitted")
    assert not out.exists()


def test_a_program_file_whose_controller_module_is_missing_is_refused_when_read(tmp_path, capsys):
    """It was found only mid-trial."""
    from sim_backend.programs.registry import IMAGES

    (tmp_path / "walk.hex").write_bytes((IMAGES / "hello.hex").read_bytes())
    program = tmp_path / "walk.toml"
    program.write_text('name = "walker"\nhex = "walk.hex"\ncontroller = "no_such_mod.w:Walk"\n')
    spec = tmp_path / "spec.toml"
    spec.write_text('program = "walker"\nduration_s = 5\n[robots]\ncount = 3\n')
    out = tmp_path / "out"
    argv = ["trial", "run", str(spec), "--backend", "sim", "--programs", str(program)]
    status = run_cli([*argv, "--out", str(out)])
    one_line(capsys, status, f"program file {program}: controller: cannot import no_such_mod.w")
    assert not out.exists()

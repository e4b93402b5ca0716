"""Bad input is one line naming what and where, before any work: files nested too deeply to
parse, sizes that would not fit in memory, controller options and modules that do not exist,
values that are not numbers."""

from __future__ import annotations

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from calibration.errors import CalibrationError
from calibration.profiles import load_profile
from calibration.session import LabFolder
from sim_backend.executors.parts import SETTINGS_FILE, PartsError, PartStore
from sim_backend.programs.builds import MANIFEST, FirmwareBuildError, read_manifest
from station.trials.ensemble import STATE_NAMES_KEY, EnsembleError, read_state_names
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

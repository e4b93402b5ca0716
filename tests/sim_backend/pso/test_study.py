"""Study-level guarantees: results are a pure function of configuration and seed, and the same
runs computed in separate chunks or processes give identical rows."""

import pandas as pd
import pytest
from pandas.testing import assert_frame_equal

from sim_backend.executors.local import LocalExecutor
from sim_backend.pso.config import StudyConfig
from sim_backend.pso.outputs import write_study
from sim_backend.pso.study import chunk_count, iter_study, run_chunk, scenarios
from sim_backend.pso.tables import runs_table, summary_table

SMALL = dict(runs=12, iterations=12, particles=12, chunk_runs=5)


def table(config, **kwargs):
    return runs_table(config, list(iter_study(config, **kwargs)))


def test_scenarios_cover_functions_algorithms_and_noise_levels():
    config = StudyConfig(**SMALL)
    cells = scenarios(config)
    assert len(cells) == 3 * 2 * 4
    assert {c.noise for c in cells if c.function == "rastrigin"} == {0.0, 0.5, 1.0, 1.5}
    assert chunk_count(config) == 3


def test_same_configuration_same_rows():
    config = StudyConfig(functions=("rastrigin",), **SMALL)
    assert_frame_equal(table(config), table(config))
    other = StudyConfig(functions=("rastrigin",), seed=1, **SMALL)
    assert not table(config)["accuracy"].equals(table(other)["accuracy"])


def test_chunks_computed_separately_and_in_processes_give_identical_rows():
    config = StudyConfig(functions=("sphere",), algorithms=("npso",), **SMALL)
    whole = table(config)
    pieces = [run_chunk(config, s, k) for s in scenarios(config) for k in reversed(range(3))]
    separately = runs_table(config, pieces).sort_values(["noise", "run"], ignore_index=True)
    assert_frame_equal(whole.sort_values(["noise", "run"], ignore_index=True), separately)
    assert_frame_equal(whole, table(config, executor=LocalExecutor(workers=2)))


def test_fewer_runs_are_a_prefix_and_a_subset_of_scenarios_gives_the_same_rows():
    full = table(StudyConfig(functions=("sphere", "rosenbrock"), **SMALL))
    fewer = table(StudyConfig(functions=("rosenbrock",), **{**SMALL, "runs": 7}))
    expected = full[(full["function"] == "rosenbrock") & (full["run"] < 7)].reset_index(drop=True)
    assert_frame_equal(fewer, expected)


def test_summary_has_the_spec_columns_and_consistent_figures():
    config = StudyConfig(functions=("rastrigin",), **SMALL)
    runs = table(config)
    summary = summary_table(config, runs)
    assert len(summary) == 2 * 4
    for column in [
        "acc_max",
        "acc_mean",
        "acc_min",
        "consistency",
        "acc_std",
        "success_radius",
        "success_diameter",
        "basin",
        "first_ring",
        "second_ring",
    ]:
        assert column in summary.columns
    assert (summary["acc_min"] <= summary["acc_mean"]).all()
    assert (summary["acc_mean"] <= summary["acc_max"]).all()
    # consistency is a sum over runs, the std its root-mean: consistency = std * sqrt(runs)
    assert summary["consistency"].to_numpy() == pytest.approx(
        summary["acc_std"].to_numpy() * 12**0.5
    )
    shares = summary[["basin", "first_ring", "second_ring"]].sum(axis=1)
    assert (shares <= 1.0 + 1e-12).all()
    assert (summary["success_radius"] <= summary["success_diameter"]).all()


def test_stopping_early_keeps_finished_chunks():
    config = StudyConfig(functions=("sphere",), algorithms=("pso",), **SMALL)
    done = []
    for chunk in iter_study(config):
        done.append(chunk)
        if len(done) == 2:
            break
    runs = runs_table(config, done)
    assert isinstance(runs, pd.DataFrame) and len(runs) == 10


def test_an_interrupted_study_s_folder_holds_only_its_own_outputs(tmp_path):
    """A full study of two functions, then an interrupted one of sphere into the same folder."""
    earlier = StudyConfig(functions=("sphere", "rosenbrock"), algorithms=("pso",), **SMALL)
    write_study(earlier, table(earlier), tmp_path)
    assert "Runs finished: all 96." in (tmp_path / "summary.md").read_text()
    assert {p.name for p in (tmp_path / "figures").iterdir()} == {"sphere.png", "rosenbrock.png"}

    config = StudyConfig(functions=("sphere",), algorithms=("pso",), **SMALL)
    finished = []
    for chunk in iter_study(config):
        finished.append(chunk)
        if len(finished) == 2:  # stopped after two chunks of five runs
            break
    outputs = write_study(config, runs_table(config, finished), tmp_path)
    markdown = (tmp_path / "summary.md").read_text()
    assert "**Interrupted**: 10 of 48 runs finished" in markdown
    assert "Runs finished: all" not in markdown
    assert [p.name for p in (tmp_path / "figures").iterdir()] == ["sphere.png"]
    assert outputs.figures == [tmp_path / "figures" / "sphere.png"]
    assert set(pd.read_csv(tmp_path / "summary.csv")["function"]) == {"sphere"}
    assert len(pd.read_parquet(tmp_path / "runs.parquet")) == 10

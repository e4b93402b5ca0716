"""The sensitivity table on an executor with its parts: resumed, it is the table of one go."""

import pytest
from pandas.testing import assert_frame_equal

from sim_backend.executors.local import LocalExecutor
from sim_backend.executors.parts import PartsError
from sim_backend.study.config import Condition, StudyConfig
from sim_backend.study.sensitivity import (
    finished_sensitivity_ticks,
    run_sensitivity,
    total_sensitivity_ticks,
)

STUDY = StudyConfig(
    algorithms=("pvm",),
    conditions=(Condition(distance_noise=10, msg_success=0.8),),
    runs=2,
    robots=6,
    duration_s=4,
    chunk_runs=1,
)  # 12 variants x 2 chunks of one run; 124 ticks each
CHUNK_TICKS = 6 * 124


@pytest.fixture(scope="module")
def whole():
    """The table in one go, in this process, without parts."""
    return run_sensitivity(STUDY)


def test_an_interrupted_table_resumes_with_only_the_missing_chunks(whole, tmp_path):
    def five_parts_written() -> bool:
        return len(list(tmp_path.glob("variants/*/parts/*.runs.parquet"))) >= 5

    first = run_sensitivity(STUDY, stop=five_parts_written, out=tmp_path)
    assert not first.complete and list(first.results) == ["baseline", "kilombo"]
    assert finished_sensitivity_ticks(STUDY, tmp_path) == 5 * CHUNK_TICKS
    reports = []
    with LocalExecutor() as executor:
        resumed = run_sensitivity(STUDY, reports.append, executor=executor, out=tmp_path)
    assert resumed.complete
    assert sum(reports) == total_sensitivity_ticks(STUDY) - 5 * CHUNK_TICKS
    assert_frame_equal(resumed.table, whole.table)
    for name, result in whole.results.items():
        assert_frame_equal(resumed.results[name].runs, result.runs)


def test_a_folder_of_another_studys_variants_is_refused_naming_the_variant(tmp_path):
    run_sensitivity(STUDY, stop=lambda: any(tmp_path.glob("variants/*/parts/*.runs.parquet")), out=tmp_path)  # fmt: skip
    other = STUDY.model_copy(update={"robots": 7})
    with pytest.raises(PartsError, match=r"variant baseline: holds a study made with other settings: robots \(here 7, there 6\)"):  # fmt: skip
        finished_sensitivity_ticks(other, tmp_path)

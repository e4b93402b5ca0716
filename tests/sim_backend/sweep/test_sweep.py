"""kilostation sweep: points from a file, one table, resumable, the same on every executor."""

import matplotlib.image
import pandas as pd
import pytest
from pandas.testing import assert_frame_equal

from sim_backend.executors.ray_cluster import RayExecutor
from sim_backend.study.runner import world_config
from sim_backend.sweep.runner import run_sweep
from sim_backend.sweep.spec import SweepSpecError, load_sweep, parse_sweep
from sim_backend.world.rules import resolve_rules
from station.apps.cli import main

GRID = """
[study]
algorithm = "cpvm"
runs = 3
duration_s = 4
comms_radius_mm = 60.0

[grid]
robots = [6, 9]
msg_success = [1.0, 0.7]
"""


def test_a_sweep_resumed_after_an_interruption_gives_the_uninterrupted_table(tmp_path, ray_cluster):
    spec = tmp_path / "sweep.toml"
    spec.write_text(GRID)
    whole = tmp_path / "whole"
    assert main(["sweep", str(spec), "--out", str(whole)]) == 0
    table = pd.read_parquet(whole / "sweep.parquet")
    assert table["point"].tolist() == ["p000", "p001", "p002", "p003"]
    assert table[["robots", "msg_success"]].values.tolist() == [[6, 1], [6, 0.7], [9, 1], [9, 0.7]]
    assert (table["runs"] == 3).all() and table["complete"].all()
    assert (whole / "figures" / "robots.png").is_file()
    assert (whole / "figures" / "msg_success.png").is_file()
    assert "All 4 points finished." in (whole / "sweep.md").read_text()

    resumed = tmp_path / "resumed"

    def two_parts_written() -> bool:
        return len(list(resumed.glob("points/*/parts/*.runs.parquet"))) >= 2

    with RayExecutor() as executor:
        first = run_sweep(load_sweep(spec), resumed, executor, stop=two_parts_written)
    assert 2 <= first.points_complete < 4 and len(first.table) == first.points_complete
    assert main(["sweep", str(spec), "--out", str(resumed)]) == 0
    assert_frame_equal(pd.read_parquet(resumed / "sweep.parquet"), table)
    assert (resumed / "sweep.csv").read_text() == (whole / "sweep.csv").read_text()


def test_a_list_of_points_over_a_category_draws_it_on_its_own_axis(tmp_path):
    spec = tmp_path / "points.toml"
    spec.write_text(
        "[study]\nrobots = 6\nruns = 2\nduration_s = 4\ndistance_noise = 10.0\n"
        '[[points]]\nalgorithm = "pvm"\n[[points]]\nalgorithm = "s-cpvm"\n'
    )
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out)]) == 0
    table = pd.read_csv(out / "sweep.csv")
    assert table["algorithm"].tolist() == ["pvm", "s-cpvm"]
    assert (table["distance_noise"] == 10).all() and (table["msg_success"] == 1).all()
    image = matplotlib.image.imread(out / "figures" / "algorithm.png")
    assert image.shape[0] > 500 and image.shape[1] > 800


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "[grid]\nrobtos = [1, 2]\n",
            "[grid]: unknown parameter 'robtos' (did you mean 'robots'?)",
        ),
        ("[grid]\nrobots = 30\n", "[grid] robots must be a non-empty list of values"),
        ("[study]\nruns = 2\n", "no points: give a [grid] or [[points]] tables"),
        ("[grid]\nrobots = [1]\n[[points]]\nrobots = 2\n", "give [grid] or [[points]], not both"),
        ("[grid]\nrobots = [5, 0]\n", "point 2 (robots=0): robots: Input should be greater"),
        ("[grid]\nworld.comms.radius = [5]\n", "unknown parameter 'world.comms.radius'"),
        ("[sweep]\nrobots = [5]\n", "unknown table(s) sweep (use study, grid or points)"),
        ('[grid]\nworld.rules = ["kilombo"]\n', "'world.rules' is set by the preset"),
    ],
)
def test_a_wrong_sweep_file_is_one_line_naming_file_and_key(tmp_path, capsys, text, message):
    spec = tmp_path / "bad.toml"
    spec.write_text(text)
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(
        f"kilostation sweep: error: sweep file {spec}: "
    )
    assert message in err
    assert not (tmp_path / "out").exists()


def test_world_paths_reach_the_points_world():
    sweep = parse_sweep(
        {"study": {"world.comms.period_ticks": 8}, "grid": {"arena_width_mm": [500.0, 800.0]}},
        "inline",
    )
    worlds = [point.study.world for point in sweep.points]
    assert [w.arena.width_mm for w in worlds] == [500.0, 800.0]
    assert {w.comms.period_ticks for w in worlds} == {8}
    assert sweep.swept == ("arena_width_mm",)
    with pytest.raises(SweepSpecError, match="period_ticks: Input should be greater"):
        parse_sweep({"grid": {"world.comms.period_ticks": [0]}}, "inline")


def test_a_sweep_over_the_rule_sets_and_one_rule_reaches_each_points_world():
    sweep = parse_sweep(
        {
            "study": {"count": "ticks", "msg_success": 0.9},
            "grid": {"preset": ["thesis", "kilombo"], "world.contacts.model": ["station"]},
        },
        "inline",
    )
    rules = []
    for point in sweep.points:
        study = point.study
        assert study.count == "ticks"
        rules.append(resolve_rules(world_config(study, study.conditions[0])))
    assert [(r.time_step_s, r.walls, r.period_ticks) for r in rules] == [
        (None, True, 16),
        (0.02, False, 15),
    ]
    assert {r.contacts for r in rules} == {
        "station"
    }  # a rule set on its own wins over the preset's

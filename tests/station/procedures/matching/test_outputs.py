"""A comparison's files read back: match.json's keys, report.md, the figures and match.rrd."""

import json

import numpy as np
import pytest

from station.procedures.matching import compare, write_outputs
from station.procedures.matching.align import thinned
from station.procedures.matching.recording import read_blueprint
from station.procedures.recording import read_entities, recording_ids
from tests.station.procedures.matching.conftest import as_real, context

TOP_KEYS = {
    "schema", "headline", "checks", "summary", "alignment", "context", "settings", "envelope",
    "motion", "successes", "swarm_test", "convergence", "final_positions", "states", "files",
    "trial",
}  # fmt: skip
ROBOT_ENVELOPE_KEYS = {
    "uid", "share_inside", "share_percentile", "member_share_median", "median_distance_mm",
    "rmse_mm", "max_distance_mm", "median_spread_mm", "distance_to_spread",
}  # fmt: skip
ROBOT_MOTION_KEYS = {"uid", "sim_segments", "moved_mm", "sim_moved_mm", "sim_least_moved_mm"} | {
    f"{kind}_{figure}"
    for kind in ("straight", "left", "right")
    for figure in ("rate", "segments", "assumed", "error", "sim_rate")
}


@pytest.fixture(scope="module")
def written(pool, ensemble, tmp_path_factory):
    result = compare(as_real(pool, 0), ensemble, context())
    out = tmp_path_factory.mktemp("match")
    return result, write_outputs(result, out, recording_id="match-test"), out


def refuse_constants(name):
    raise AssertionError(f"match.json holds {name}")


def test_match_json_holds_every_section_under_its_documented_keys(written):
    result, files, out = written
    data = json.loads(files.json.read_text(), parse_constant=refuse_constants)
    assert set(data) == TOP_KEYS
    assert data["schema"] == "kilostation.match/2"
    assert data["states"] is None  # the real run carries no program states read by a camera
    assert data["headline"] == result.headline
    assert [c["name"] for c in data["checks"]] == [
        "final_positions", "swarm_envelope_share", "robot_envelope_outliers",
        "successes", "robot_motion",
    ]  # fmt: skip
    robots = len(result.aligned.uid)
    assert data["alignment"]["robots"] == robots and data["alignment"]["ensemble_runs"] == 24
    assert data["alignment"]["median_run"] in data["alignment"]["ensemble_run_labels"]
    envelope = data["envelope"]
    assert [set(r) for r in envelope["robots"]] == [ROBOT_ENVELOPE_KEYS] * robots
    assert envelope["most_divergent"] == list(result.envelope.most_divergent)
    assert np.array(envelope["member_shares"]).shape == (24, robots)
    assert set(envelope["series"]) == {
        "t_s",
        "robots_inside",
        "median_distance_mm",
        "median_spread_mm",
    }
    assert [set(r) for r in data["motion"]["robots"]] == [ROBOT_MOTION_KEYS] * robots
    successes = data["successes"]
    assert set(successes["real"]) == {"count", "first_s", "half_s", "robot_times_s"}
    assert len(successes["ensemble"]["half_s"]) == 24
    assert set(successes["percentiles"]) == {"count", "first_s", "half_s"}
    assert set(successes["curve_test"]) == {"distance", "baseline", "baseline_median", "p_value"}
    assert len(successes["curve_test"]["baseline"]) == 24
    assert set(data["swarm_test"]) == {"final_positions_p", "successes_p", "p_value"}
    series = data["convergence"]["series"]
    assert set(series) == {
        "t_s", "real_best", "real_mean", "sim_best_mean", "sim_best_p10", "sim_best_p90",
        "sim_mean_mean", "sim_mean_p10", "sim_mean_p90",
    }  # fmt: skip
    points = len(thinned(len(result.aligned.t_s), result.settings.series_points))
    assert {len(v) for v in series.values()} == {points}
    final = data["final_positions"]
    assert final["p_value"] == pytest.approx(result.swarm.final.test.p_value)
    assert len(final["baseline_mm"]) == 24 and len(final["real_mm"]) == len(final["uids"])
    for name in data["files"]["figures"].values():
        assert (out / name).is_file()
    assert (out / data["files"]["recording"]).is_file()


def test_figures_are_pngs_and_the_report_shows_them(written):
    import matplotlib.image

    result, files, out = written
    assert set(files.figures) == {
        "trajectories",
        "convergence",
        "envelope",
        "motion",
        "final_positions",
    }
    for path in files.figures.values():
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert min(matplotlib.image.imread(path).shape[:2]) > 300
    report = files.report.read_text()
    assert f"matched trial: {result.headline.upper()}" in report
    for path in files.figures.values():
        assert f"]({path.relative_to(out).as_posix()})" in report
    for uid in result.envelope.most_divergent:
        assert f"uid {uid} (" in report


def test_the_recording_holds_both_runs_the_envelope_and_the_series(written):
    result, files, _ = written
    assert recording_ids(files.recording) == [("kilostation", "match-test")]
    entities = read_entities(files.recording)
    expected = {
        f"/{side}/arena/{part}" for side in ("real", "sim") for part in ("robots", "headings", "paths", "field")
    } | {"/sim/arena/envelope", "/divergence/distance_mm", "/divergence/robots_inside"} | {
        f"/convergence/{kind}/{part}" for kind in ("best", "mean") for part in ("real", "sim_mean", "sim_p10", "sim_p90")
    }  # fmt: skip
    assert expected <= set(entities)
    rows = len(thinned(len(result.aligned.t_s), result.settings.series_points))
    robots = len(result.aligned.uid)
    for side in ("real", "sim"):
        table = entities[f"/{side}/arena/robots"]
        assert {"time", "tick"} <= set(table.column_names)
        assert table.num_rows == rows
    real = entities["/real/arena/robots"]
    sim = entities["/sim/arena/robots"]
    # the same uids in the same colours on both sides
    real_colours = dict(
        zip(real["Points2D:labels"][0].as_py(), real["Points2D:colors"][0].as_py(), strict=True)
    )
    sim_colours = dict(
        zip(sim["Points2D:labels"][0].as_py(), sim["Points2D:colors"][0].as_py(), strict=True)
    )
    assert real_colours == sim_colours and len(real_colours) == robots
    # the median simulated run's first poses are its logged ones (arena y drawn down)
    run = result.envelope.median_run
    first = np.array(sim["Points2D:positions"][0].as_py())
    assert np.allclose(first[:, 0], result.aligned.sim.x_mm[run, 0])
    assert np.allclose(first[:, 1], -result.aligned.sim.y_mm[run, 0])
    envelope = entities["/sim/arena/envelope"]
    assert len(envelope["LineStrips2D:strips"][0].as_py()) == robots
    assert real["time"].to_pylist() == envelope["time"].to_pylist()
    distances = entities["/divergence/distance_mm"]
    assert max(len(v or []) for v in distances["Scalars:scalars"].to_pylist()) == robots


def test_the_blueprint_puts_real_and_simulated_side_by_side_with_an_overlay(written):
    _, files, _ = written
    blueprint = read_blueprint(files.recording)
    views = {v["name"]: v for v in blueprint["views"]}
    assert views["real"] == {"class": "2D", "name": "real", "origin": "/real/arena"}
    assert views["simulated (median run)"]["origin"] == "/sim/arena"
    assert views["overlay"]["origin"] == "/"
    assert views["divergence"]["class"] == "TimeSeries"
    assert views["convergence"]["origin"] == "/convergence"
    rows = [c["contents"] for c in blueprint["containers"] if c["kind"] == "horizontal"]
    assert ["real", "simulated (median run)", "overlay"] in rows
    assert ["divergence", "convergence"] in rows


def test_outputs_without_a_recording(pool, ensemble, tmp_path):
    result = compare(as_real(pool, 3), ensemble, context())
    files = write_outputs(result, tmp_path, recording=False)
    assert files.recording is None and not (tmp_path / "match.rrd").exists()
    assert "recording" not in json.loads(files.json.read_text())["files"]

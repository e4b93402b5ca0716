"""kilostation swarm-study --robustness and RW-PVM's options, end to end through the CLI."""

import pandas as pd
import pytest

from station.apps.cli import main

SMALL = ["--robots", "8", "--runs", "2", "--duration", "20", "--conditions", "0:1,10:0.8"]


def test_the_robustness_study_runs_small_through_the_cli(tmp_path):
    out = tmp_path / "robust"
    args = ["swarm-study", "--out", str(out), "--robustness", "0,30", "--algorithms"]
    assert main([*args, "cpvm,rw-pvm", *SMALL]) == 0
    table = pd.read_csv(out / "robustness.csv")
    assert len(table) == 2 * 2 * 3  # algorithms x spreads x (two conditions and pooled)
    assert set(table["spread_pct"]) == {0.0, 30.0} and set(table["algorithm"]) == {"cpvm", "rw-pvm"}
    assert (table["runs"] == 2).all() and table["success_pct"].between(0, 100).all()
    summary = (out / "summary.md").read_text()
    assert "| algorithm | spread 0% | spread 30% |" in summary and "| rw-pvm |" in summary
    assert (out / "figures" / "robustness.png").stat().st_size > 10_000
    for spread in ("s0", "s30"):
        assert "| algorithm |" in (out / "spreads" / spread / "summary.md").read_text()
    # Run again: every chunk is kept, so nothing is recomputed and the table is the same.
    assert main([*args, "cpvm,rw-pvm", *SMALL]) == 0
    pd.testing.assert_frame_equal(pd.read_csv(out / "robustness.csv"), table)


@pytest.mark.parametrize(
    "option, value, fragment",
    [
        ("--rw-weights", "-1,1,1", "a weight is negative"),
        ("--rw-weights", "0,0,0", "the weights sum to 0"),
        ("--rw-weights", "1,2", "is not three weights"),
        ("--robustness", "0,100", "is not a motor spread in percent"),
        ("--robustness", "-5", "is not a motor spread in percent"),
    ],
)
def test_bad_weights_and_spreads_are_one_line_exit_2(tmp_path, capsys, option, value, fragment):
    with pytest.raises(SystemExit) as stopped:
        main(["swarm-study", "--out", str(tmp_path / "x"), f"{option}={value}"])
    assert stopped.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert option in err and fragment in err, err
    assert not (tmp_path / "x").exists()

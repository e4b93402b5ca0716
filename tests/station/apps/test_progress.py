"""The one progress-and-interrupt helper of the commands: a bar on stderr, the first Ctrl-C as
a stop request, the uniform "interrupted" line and exit status 130."""

import os
import signal

from station.apps.progress import TRIAL_SIGNALS, interrupted, long_work


def test_the_first_ctrl_c_asks_the_work_to_stop_and_the_bar_counts_on_stderr(capsys):
    before = signal.getsignal(signal.SIGINT)
    with long_work(
        "sweep", total=10, unit="point", stopping="writing what finished", shown=True
    ) as work:
        work.update(3)
        os.kill(os.getpid(), signal.SIGINT)
        assert work.stop() and work.stop.requested
    assert signal.getsignal(signal.SIGINT) is before
    err = capsys.readouterr().err
    assert "interrupt: writing what finished (Ctrl-C again to stop at once)" in err
    assert "sweep:" in err and "3/10" in err


def test_a_new_stage_gets_a_fresh_bar_and_says_what_ctrl_c_stops_now(capsys):
    with long_work(
        "match (real)",
        total=6.0,
        unit="lab s",
        stopping="pausing",
        signals=TRIAL_SIGNALS,
        shown=True,
    ) as work:
        work.reach(-0.2)  # a sample before RUN does not move the bar back
        work.reach(7.5)  # nor past its end
        assert work.bar.n == 6.0
        work.restart("match (3 simulated runs)", 4.0, "stopping the simulated runs")
        work.reach(1.25)
        assert work.bar.n == 1.2 and work.bar.total == 4.0
        os.kill(os.getpid(), signal.SIGTERM)  # a trial's stages end on `kill` as on Ctrl-C
        assert work.stop.requested
    err = capsys.readouterr().err
    assert "match (3 simulated runs)" in err
    assert "interrupt: stopping the simulated runs (Ctrl-C again" in err


def test_off_a_terminal_the_bar_is_left_out_unless_the_command_always_shows_it(capsys):
    with long_work("swarm-study", total=5, unit="robot-ticks", stopping="writing") as work:
        work.update(5)
    assert capsys.readouterr().err == ""  # stderr is captured: not a terminal


def test_interrupted_is_one_line_naming_the_command_and_what_it_kept(capsys):
    assert interrupted("trial run", "kept 12 samples") == 130
    captured = capsys.readouterr()
    assert captured.err == "kilostation trial run: interrupted; kept 12 samples\n"
    assert captured.out == ""

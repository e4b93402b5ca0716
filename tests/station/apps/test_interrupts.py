"""The one Ctrl-C mechanism: the first signal asks to stop, the second stops at once."""

import os
import signal
import threading

import pytest

from station.apps.interrupts import StopRequest


def test_first_ctrl_c_sets_the_flag_second_raises_and_the_handler_is_restored(capsys):
    before = signal.getsignal(signal.SIGINT)
    with pytest.raises(KeyboardInterrupt), StopRequest("saving the runs") as stop:
        assert not stop() and not stop.requested
        os.kill(os.getpid(), signal.SIGINT)
        assert stop() and stop.requested  # the work goes on to its next safe point
        os.kill(os.getpid(), signal.SIGINT)
        pytest.fail("the second Ctrl-C did not stop at once")
    assert signal.getsignal(signal.SIGINT) is before
    assert capsys.readouterr().err.strip() == (
        "interrupt: saving the runs (Ctrl-C again to stop at once)"
    )


def test_other_signals_can_ask_the_same():
    before = signal.getsignal(signal.SIGTERM)
    with StopRequest(signals=(signal.SIGINT, signal.SIGTERM)) as stop:
        os.kill(os.getpid(), signal.SIGTERM)
        assert stop.requested
    assert signal.getsignal(signal.SIGTERM) is before


def test_outside_the_main_thread_nothing_is_installed():
    seen = []

    def work() -> None:
        with StopRequest() as stop:
            seen.append((signal.getsignal(signal.SIGINT), stop()))

    thread = threading.Thread(target=work)
    thread.start()
    thread.join()
    assert seen == [(signal.getsignal(signal.SIGINT), False)]

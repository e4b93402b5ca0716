"""The panel's session without a browser: actions, refusals, the log, the deadline, the safe stop.

On the simulated swarm (paced, 20 times real time) and on a virtual lab's pty; the tabs are
listeners that keep what they are told.
"""

from __future__ import annotations

import json
import struct
import threading
import time
from pathlib import Path

import pytest

from sim_backend.programs import load_registry
from sim_backend.virtual_lab.states import STATE_NAMES
from station.apps.panel.connect import Connector, panel_world
from station.apps.panel.session import PanelSession
from station.apps.panel.view import ViewPump
from station.backend import read_swarm

WAIT_S = 60.0


class Tab:
    """A listener keeping every message."""

    def __init__(self) -> None:
        self.messages: list[dict] = []
        self.views: list[bytes] = []
        self.lock = threading.Lock()

    def send_json(self, message: dict) -> None:
        with self.lock:
            self.messages.append(message)

    def send_view(self, data: bytes) -> None:
        self.views.append(data)

    def log(self) -> list[dict]:
        with self.lock:
            return [m["entry"] for m in self.messages if m["type"] == "log"]

    def texts(self, kind: str | None = None) -> list[str]:
        return [e["text"] for e in self.log() if kind is None or e["kind"] == kind]


def wait_for(condition, what: str):
    deadline = time.monotonic() + WAIT_S
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)


@pytest.fixture
def sim(tmp_path, warm_kernels):
    """A session on 3 simulated robots, its driver running, and a tab listening."""
    connector = Connector(
        read_swarm("sim", time_scale=20.0), load_registry(), world=panel_world(3, seed=1)
    )
    session = PanelSession(connector, trials_out=tmp_path / "trials")
    session.trials_out.mkdir()  # where the page's trial specs are
    session.connect()
    session.start()
    tab = Tab()
    session.add_listener(tab)
    yield session, tab
    session.close("the test ended")


def upload_cpvm(session, tab: Tab) -> None:
    """Upload cpvm and wait for the end (the panel refuses other actions meanwhile)."""
    session.submit({"action": "upload", "program": "cpvm"})
    wait_for(lambda: any(t.startswith("upload of cpvm ended") for t in tab.texts("note")), "upload")


def kilolib_states(session) -> set[str]:
    """The simulated robots' states now (looking advances the paced world to the clock)."""
    session.backend.camera_view()
    return {STATE_NAMES[c] for c in session.backend.live.swarm.state}


def test_a_tab_gets_the_state_and_the_log_first(sim):
    session, tab = sim
    hello = tab.messages[0]
    assert hello["type"] == "hello" and hello["state"]["connected"]
    assert hello["state"]["uids"] == [1, 2, 3] and not hello["state"]["has_port"]
    assert hello["log"][-1]["text"] == "connected: the sim backend, 3 robots"


def test_a_broadcast_ends_with_stop_at_its_deadline_and_every_command_is_logged(sim):
    session, tab = sim
    upload_cpvm(session, tab)
    session.submit({"action": "command", "name": "run", "duration_s": 2.0})
    wait_for(lambda: "STOP" in tab.texts("sent"), "STOP at the deadline")
    wait_for(lambda: session.state["broadcast"] is None, "the state after STOP")
    sent = [e for e in tab.log() if e["kind"] == "sent"]
    assert [e["text"].split(":")[0] for e in sent] == [
        "upload cpvm",
        "RUN (run) repeating until STOP",
        "STOP",
    ]
    run, stop = sent[1], sent[2]
    assert stop["lab_s"] - run["lab_s"] == pytest.approx(2.0, abs=0.5)
    assert all(len(e["wall"]) == len("12:34:56.789") for e in sent)
    assert kilolib_states(session) == {"RUNNING"}


def test_refusals_name_what_is_wrong_and_send_nothing(sim):
    session, tab = sim
    session.submit({"action": "command", "name": "rnu"})
    session.submit({"action": "calib", "mode": "left", "turn_left": 200})
    session.submit({"action": "message", "data": "0102030405060708090a"})
    session.submit({"action": "led"})
    session.submit({"action": "upload", "program": "no-such-program"})
    wait_for(lambda: len(tab.texts("error")) == 5, "five refusals")
    errors = tab.texts("error")
    assert errors[0].startswith("refused: command.name: Input should be 'bootload', 'run'")
    assert "turn_left 200 is above 90" in errors[1]
    assert "at most 9 data bytes, got 10" in errors[2]
    assert errors[3] == "led: the sim backend has no overhead controller (no OHC LED)"
    assert "no-such-program" in errors[4]
    assert tab.texts("sent") == []


def test_an_action_while_a_trial_runs_is_refused_and_stop_ends_the_trial(sim, tmp_path):
    session, tab = sim
    spec = session.trials_out / "long.toml"
    spec.write_text('program = "cpvm"\nduration_s = 600\n[robots]\ncount = 3\n')
    session.submit({"action": "trial_start", "spec": str(spec)})
    wait_for(lambda: (session.state["trial"] or {}).get("t_s", 0) > 1.0, "the trial to run")
    session.submit({"action": "command", "name": "sleep"})
    wait_for(lambda: tab.texts("error"), "the refusal")
    assert tab.texts("error") == ["refused command: busy with the trial (press Stop to end it)"]
    session.submit({"action": "stop"})
    wait_for(lambda: not session.state["trial"]["running"], "the trial to stop")
    trial = session.state["trial"]
    assert trial["interrupted"] and trial["samples"] > 0 and trial["t_s"] < 600
    assert any(t.startswith("RUN (run) for 1 s") for t in tab.texts("sent"))  # the spec's start
    assert any(t.startswith("safe stop (interrupted)") for t in tab.texts("sent"))
    assert kilolib_states(session) == {"IDLE"}


def test_leaving_makes_the_safe_stop(sim):
    session, tab = sim
    upload_cpvm(session, tab)
    session.submit({"action": "command", "name": "run", "keep": True})
    wait_for(lambda: kilolib_states(session) == {"RUNNING"}, "running robots")
    session.leave("the test left")
    wait_for(
        lambda: any(t.startswith("safe stop (the test left)") for t in tab.texts("note")),
        "the note",
    )
    assert kilolib_states(session) == {"IDLE"}
    assert session.state["broadcast"] is None


def test_a_port_that_cannot_be_opened_is_shown_and_the_panel_waits_for_another(tmp_path):
    from sim_backend.virtual_lab.lab import LiveLabConfig, VirtualLab

    with VirtualLab(LiveLabConfig(robots=2, time_scale=10.0, seed=2)) as lab:
        connector = Connector(read_swarm("virtual", lab=lab.lab_file()), load_registry())
        session = PanelSession(connector, trials_out=tmp_path)
        try:
            session.connect()
            session.start()
            tab = Tab()
            session.add_listener(tab)
            assert session.state["has_port"] and session.state["ports"][0]["device"] == lab.port
            session.submit({"action": "connect", "port": str(tmp_path / "no-such-port")})
            wait_for(lambda: tab.texts("error"), "the failure")
            assert "cannot open serial port" in tab.texts("error")[0]
            assert not session.state["connected"] and "no-such-port" in session.state["error"]
            session.submit({"action": "command", "name": "run"})
            wait_for(lambda: len(tab.texts("error")) == 2, "the refusal")
            assert tab.texts("error")[1] == "run: not connected (choose a port and Connect)"
            session.submit({"action": "connect", "port": lab.port})
            wait_for(lambda: session.state["connected"], "the connection")
            session.submit({"action": "led"})
            assert lab.wait_until(lambda ohc: ohc.status()["ohc"]["led"], WAIT_S)
        finally:
            session.close()


def test_connect_refuses_a_url_that_writes_files_and_stays_connected(tmp_path):
    from sim_backend.virtual_lab.lab import LiveLabConfig, VirtualLab

    kept = tmp_path / "kept.txt"
    kept.write_text("not to be truncated\n")
    with VirtualLab(LiveLabConfig(robots=2, time_scale=10.0, seed=2)) as lab:
        session = PanelSession(
            Connector(read_swarm("virtual", lab=lab.lab_file()), load_registry()),
            trials_out=tmp_path,
        )
        try:
            session.connect()
            session.start()
            tab = Tab()
            session.add_listener(tab)
            session.submit({"action": "connect", "port": f"spy://{lab.port}?file={kept}"})
            session.submit({"action": "connect", "port": f"hwgrep://{lab.port}"})
            wait_for(lambda: len(tab.texts("error")) == 2, "the refusals")
            for error, scheme in zip(tab.texts("error"), ("spy", "hwgrep"), strict=True):
                assert f"{scheme}:// is not allowed" in error, error
                assert "a device path, a pty or one of loop://, socket://, rfc2217://" in error
            assert kept.read_text() == "not to be truncated\n"
            assert session.state["connected"] and session.state["port"] == lab.port
            session.submit({"action": "led"})
            assert lab.wait_until(lambda ohc: ohc.status()["ohc"]["led"], WAIT_S)
        finally:
            session.close()


def test_a_spec_outside_the_trials_folder_is_refused_saying_nothing_about_it(sim, tmp_path):
    session, tab = sim
    secret = tmp_path / "secret.toml"
    secret.write_text('password = "hunter2"\n[vault]\nkey = 1\n')
    (session.trials_out / "linked.toml").symlink_to(secret)
    typed = [str(secret), str(tmp_path / "missing.toml"), "linked.toml", "../secret.toml", "/etc"]
    for path in typed:
        session.submit({"action": "trial_start", "spec": path})
    wait_for(lambda: len(tab.texts("error")) == len(typed), "the refusals")
    folder = session.trials_out
    for error, path in zip(tab.texts("error"), typed, strict=True):
        assert error == (
            f"the trial: refused: {path!r} is not a trial spec of this panel (one of --spec, "
            f"or a file in its trials folder {folder})"
        )
    assert session.state["trial"] is None and tab.texts("sent") == []
    (folder / "bad.toml").write_text("program = 3\n")  # inside: its problems are told
    session.submit({"action": "trial_start", "spec": "bad.toml"})
    wait_for(lambda: len(tab.texts("error")) == len(typed) + 1, "the spec's problem")
    assert "bad.toml" in tab.texts("error")[-1] and "program" in tab.texts("error")[-1]


def test_a_spec_given_with_spec_is_found_by_its_path(tmp_path, warm_kernels):
    spec = tmp_path / "given.toml"
    spec.write_text('program = "cpvm"\nduration_s = 2\n[robots]\ncount = 2\n')
    connector = Connector(
        read_swarm("sim", time_scale=20.0), load_registry(), world=panel_world(2, seed=1)
    )
    session = PanelSession(connector, trials_out=tmp_path / "trials", specs=(spec,))
    session.connect()
    session.start()
    try:
        tab = Tab()
        session.add_listener(tab)
        assert session.state["specs"] == [str(spec)]
        session.submit({"action": "trial_start", "spec": str(spec)})
        wait_for(lambda: (session.state["trial"] or {}).get("running") is False, "the trial")
        assert session.state["trial"]["error"] is None, tab.texts("error")
        assert Path(session.state["trial"]["out"]).parent == tmp_path / "trials"
    finally:
        session.close("the test ended")


def test_a_listening_tab_gets_the_simulated_camera_with_every_robot(sim):
    session, tab = sim
    pump = ViewPump(session)
    pump.start()
    try:
        wait_for(lambda: len(tab.views) >= 3, "three views")
    finally:
        pump.close()
    data = tab.views[-1]
    length = struct.unpack(">I", data[:4])[0]
    header = json.loads(data[4 : 4 + length])
    assert [robot["uid"] for robot in header["robots"]] == [1, 2, 3]
    assert all(robot["state"] == "seen" and robot["px"] for robot in header["robots"])
    assert data[4 + length : 4 + length + 2] == b"\xff\xd8"  # a JPEG


def test_a_matched_trial_runs_the_swarm_then_the_simulated_runs_and_serves_its_report(
    sim, tmp_path
):
    from station.apps.panel import reports

    session, tab = sim
    spec = session.trials_out / "match.toml"
    spec.write_text('program = "cpvm"\nduration_s = 6\nsample_hz = 4\n[robots]\ncount = 3\n')
    session.submit({"action": "trial_start", "spec": str(spec), "matched": True, "runs": 3})
    wait_for(lambda: (session.state["trial"] or {}).get("phase") == "done", "the match")
    trial = session.state["trial"]
    assert not trial["running"] and trial["headline"] in ("agree", "disagree")
    out = Path(trial["out"])
    assert trial["report"] == f"/trials/{out.name}/report"
    assert json.loads((out / "match.json").read_text())["trial"]["ensemble_runs"] == 3
    page = reports.report_html(session.trials_out, out.name)
    assert "<table>" in page and page.count("<img") == 5
    assert reports.figure_path(session.trials_out, out.name, "trajectories.png").is_file()
    for name, file in ((out.name, "../match.json"), ("..", "x.png"), (out.name, "nope.png")):
        with pytest.raises(reports.NotServed):
            reports.figure_path(session.trials_out, name, file)
    assert any(t.startswith("matched trial: ") for t in tab.texts("note"))
    assert kilolib_states(session) == {"IDLE"}  # the swarm paused after its real run


def test_stop_during_the_simulated_runs_keeps_the_real_run(sim, tmp_path):
    session, tab = sim
    spec = session.trials_out / "match.toml"
    spec.write_text('program = "cpvm"\nduration_s = 40\nsample_hz = 20\n[robots]\ncount = 3\n')
    session.submit({"action": "trial_start", "spec": str(spec), "matched": True, "runs": 1000})
    wait_for(lambda: (session.state["trial"] or {}).get("phase") == "simulating", "simulating")
    session.submit({"action": "stop"})
    wait_for(lambda: not session.state["trial"]["running"], "the match to stop")
    trial = session.state["trial"]
    out = Path(trial["out"])
    assert trial["interrupted"] and trial["headline"] is None and trial["report"] is None
    assert (out / "real" / "summary.json").exists() and not (out / "match.json").exists()
    assert any(f"--real-from {out}" in t for t in tab.texts("note"))


def test_a_matched_trial_of_a_program_the_simulator_cannot_run_is_refused_first(sim, tmp_path):
    session, tab = sim
    from sim_backend.programs.stand_in import stand_in_hex

    image = tmp_path / "unregistered.hex"
    image.write_text(stand_in_hex("unregistered"))
    spec = session.trials_out / "match.toml"
    spec.write_text(f'program = "{image}"\nduration_s = 6\n[robots]\ncount = 3\n')
    session.submit({"action": "trial_start", "spec": str(spec), "matched": True})
    wait_for(lambda: tab.texts("error"), "the refusal")
    assert "no simulator controller" in tab.texts("error")[0], tab.texts("error")
    assert list(session.trials_out.iterdir()) == [spec]  # no trial folder

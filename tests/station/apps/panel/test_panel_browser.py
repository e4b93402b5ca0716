"""The panel in a real headless browser, against a virtual lab 10 times faster than real time.

What a person at the arena relies on: Run makes the robots run; an upload shows its progress
and leaves every robot holding the image; the calibration dialog's Test and Save reach the
robots as the right CALIB bytes (their motor values and EEPROM say so); the camera view shows
every robot where it is; two tabs show the same; closing the last tab stops the swarm.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest
from intelhex import IntelHex

from ohc_protocol.program import load_hex
from sim_backend.programs import load_registry
from tests.station.apps.panel import browser as chromium
from tests.station.apps.panel.conftest import GRACE_S, ROBOTS

if chromium.missing():
    pytest.skip(chromium.missing(), allow_module_level=True)

pytestmark = pytest.mark.slow

WAIT_S = 60.0  # wall seconds for the lab to get somewhere (the machine may be busy)


@pytest.fixture
def browser():
    made = chromium.Browser()
    yield made
    made.close()


def states(panel) -> set[str]:
    return {robot.state for robot in panel.lab.robots}


def wait_states(panel, wanted: set[str]) -> None:
    assert panel.lab.wait_until(lambda ohc: set(ohc.states()) == wanted, WAIT_S), states(panel)


def log_texts(browser) -> list[str]:
    return browser.js(
        "return [...document.querySelectorAll('#log td.text')].map(cell => cell.textContent)"
    )


def test_run_makes_every_robot_running_and_pause_makes_it_idle(panel, browser):
    browser.open_panel(panel.url)
    browser.click("btn-upload")  # the first registered program, one pass is enough here
    browser.wait_for(lambda: "ended by" in browser.text("upload-status"), WAIT_S, "the upload")
    browser.fill("duration", 2)
    browser.click("btn-run")
    wait_states(panel, {"RUNNING"})
    browser.click("btn-pause")
    wait_states(panel, {"IDLE"})
    browser.wait_for(lambda: stop_after_pause(log_texts(browser)), WAIT_S, "STOP after the pause")
    assert any(text.startswith("RUN (run)") for text in log_texts(browser))


def stop_after_pause(texts: list[str]) -> bool:
    """Whether the log shows the pause's WAKEUP, then STOP."""
    pauses = [i for i, text in enumerate(texts) if text.startswith("WAKEUP (pause)")]
    return bool(pauses) and "STOP" in texts[pauses[-1] :]


def hex_file(pages: int) -> tuple[str, bytes]:
    """An Intel-HEX text of ``pages`` pages of counting bytes, and its image."""
    image = bytes((i * 7) % 251 for i in range(pages * 128))
    hexfile = IntelHex()
    hexfile.frombytes(image)
    text = io.StringIO()
    hexfile.write_hex_file(text)
    return text.getvalue(), image


def test_an_upload_shows_its_progress_and_every_robot_ends_holding_the_image(
    panel, browser, tmp_path
):
    text, image = hex_file(12)
    path = tmp_path / "counting.hex"
    path.write_text(text)
    browser.open_panel(panel.url)
    browser.js(  # remember every value the progress bar takes
        "const bar = document.getElementById('upload-progress');"
        "window.seen = [];"
        "setInterval(() => window.seen.push([bar.value, bar.max]), 5);"
    )
    browser.driver.find_element("id", "hex-file").send_keys(str(path))
    browser.fill("passes", 6)
    browser.click("btn-upload")
    status = browser.wait_for(
        lambda: "ended by" in browser.text("upload-status") and browser.text("upload-status"),
        WAIT_S,
        "the upload to end",
    )
    assert "ended by passes: 6 complete passes" in status, status
    seen = browser.js("return window.seen")
    partial = [value for value, top in seen if 0 < value < top]
    assert len(set(partial)) >= 2, seen[-20:]  # the bar moved through the upload
    assert seen[-1][0] == seen[-1][1]
    program = load_hex(path)
    for robot in panel.lab.robots:
        assert robot.flash[: len(image)] == image
        assert robot.program_hash == program.sha256
    assert any("not a registered program" in note for note in panel.notes)


def calib_data(browser) -> list[str]:
    return [text for text in log_texts(browser) if text.startswith("CALIB")]


def test_the_calibration_dialog_tests_saves_and_closes_as_kilogui(panel, browser):
    before = [robot.saved_calibration for robot in panel.lab.robots]
    browser.open_panel(panel.url)
    browser.click("btn-calibrate")
    browser.wait_for(lambda: browser.js("return document.getElementById('calib-dialog').open"))
    browser.fill("cal-left", 71)
    browser.click("cal-test-left")
    assert panel.lab.wait_until(
        lambda ohc: all(
            r.motion == "LEFT" and r.calibration["turn_left"] == 71 for r in ohc.robots
        ),
        WAIT_S,
    )
    browser.fill("cal-straight-left", 64)
    browser.fill("cal-straight-right", 66)
    browser.click("cal-test-straight")
    assert panel.lab.wait_until(lambda ohc: all(r.motion == "STRAIGHT" for r in ohc.robots), WAIT_S)
    browser.click("cal-save")
    wait_states(panel, {"IDLE"})  # SAVE writes EEPROM, then IDLE
    for robot, old in zip(panel.lab.robots, before, strict=True):
        saved = robot.saved_calibration
        assert (saved["turn_left"], saved["straight_left"], saved["straight_right"]) == (71, 64, 66)
        assert saved["turn_right"] == old["turn_right"] and saved["uid"] == old["uid"]
    browser.wait_for(lambda: len(calib_data(browser)) == 3, WAIT_S, "three CALIB entries")
    assert calib_data(browser) == [  # mode, uid (2), tl, tr, sl, sr, 0, 0
        "CALIB TURN_LEFT data 02 00 00 47 46 41 41 00 00 repeating until STOP",
        "CALIB STRAIGHT data 04 00 00 47 46 40 42 00 00 repeating until STOP",
        "CALIB SAVE data 00 00 00 47 46 40 42 00 00 repeating until STOP",
    ]
    packets = panel.lab.status()["ohc"]["packets"]
    browser.click("cal-close")
    browser.wait_for(lambda: not browser.js("return document.getElementById('calib-dialog').open"))
    browser.wait_for(
        lambda: sum(t.startswith("WAKEUP (wakeup)") for t in log_texts(browser)) == 2,
        WAIT_S,
        "two WAKEUPs",
    )
    assert panel.lab.wait_until(
        lambda ohc: ohc.status()["ohc"]["packets"]["FORWARDMSG"] == packets["FORWARDMSG"] + 2,
        WAIT_S,
    )


def test_the_camera_view_shows_every_robot_where_it_is(panel, browser):
    browser.open_panel(panel.url)
    browser.wait_for(lambda: browser.js("return window.kilostationPanel.views") >= 5, WAIT_S)
    view = browser.js("return window.kilostationPanel.lastView")
    robots = {robot["uid"]: robot for robot in view["robots"]}
    assert set(robots) == {robot.uid for robot in panel.lab.robots}
    _, x, y, _ = panel.lab.poses()
    for uid, tx, ty in zip([r.uid for r in panel.lab.robots], x, y, strict=True):
        assert robots[uid]["state"] == "seen"
        assert np.hypot(robots[uid]["mm"][0] - tx, robots[uid]["mm"][1] - ty) < 10.0
    # each robot's ring is drawn on the canvas, in the colour of a robot seen
    ring = browser.js(
        """
        const canvas = document.getElementById('view');
        const ctx = canvas.getContext('2d');
        return window.kilostationPanel.lastView.robots.map(robot => {
          const [x, y] = robot.px;
          const r = Math.hypot(robot.head[0] - x, robot.head[1] - y) * 16.5 / 45;
          let green = 0;
          for (let k = 0; k < 36; k++) {
            const a = k * Math.PI / 18;
            const p = ctx.getImageData(Math.round(x + r * Math.cos(a)), Math.round(y + r * Math.sin(a)), 1, 1).data;
            if (p[1] > 170 && p[0] < 120 && p[2] < 170) green += 1;
          }
          return green;
        });
        """
    )
    assert len(ring) == ROBOTS and min(ring) >= 12, ring
    rows = browser.js(
        "return [...document.querySelectorAll('#robots tbody tr')].map(row => Number(row.dataset.uid))"
    )
    assert sorted(rows) == sorted(robots)


def test_two_tabs_show_the_same_state_and_the_same_log(panel, browser):
    driver = browser.driver
    browser.open_panel(panel.url)
    first = driver.current_window_handle
    driver.switch_to.new_window("tab")
    browser.open_panel(panel.url)
    browser.click("keep")
    browser.click("btn-voltage")
    browser.wait_for(lambda: "VOLTAGE repeating until Stop" in browser.text("broadcast"))
    driver.switch_to.window(first)
    browser.wait_for(lambda: "VOLTAGE repeating until Stop" in browser.text("broadcast"))
    logs = []
    for handle in (first, driver.window_handles[-1]):
        driver.switch_to.window(handle)
        logs.append(log_texts(browser))
    assert logs[0] == logs[1] and any(t.startswith("VOLTAGE") for t in logs[0])
    browser.click("btn-stop")
    browser.wait_for(lambda: browser.text("broadcast") == "quiet")


def test_closing_the_last_tab_makes_the_safe_stop(panel, browser):
    browser.open_panel(panel.url)
    browser.click("btn-upload")
    browser.wait_for(lambda: "ended by" in browser.text("upload-status"), WAIT_S, "the upload")
    browser.click("keep")
    browser.click("btn-run")
    wait_states(panel, {"RUNNING"})
    browser.driver.get("about:blank")  # the tab leaves the panel
    wait_states(panel, {"IDLE"})
    assert panel.lab.wait_until(lambda ohc: ohc.status()["ohc"]["broadcast"] is None, WAIT_S)
    assert any(
        note.startswith(f"the last panel tab closed {GRACE_S:g} s ago") for note in panel.notes
    ), panel.notes
    browser.wait_for(
        lambda: any(n.startswith("safe stop (the last panel tab closed") for n in panel.notes),
        WAIT_S,
        "the safe stop's note",
    )


def test_a_trial_from_a_spec_shows_its_time_and_successes_and_writes_its_files(
    panel, browser, tmp_path
):
    spec = panel.session.trials_out / "short.toml"
    spec.parent.mkdir()
    spec.write_text(
        f'program = "cpvm"\nduration_s = 8\nsample_hz = 4\nseed = 1\n[robots]\ncount = {ROBOTS}\n'
    )
    browser.open_panel(panel.url)
    browser.fill("trial-spec", spec.name)  # a spec in the trials folder, by its name
    browser.click("btn-trial")
    browser.wait_for(lambda: browser.text("trial-status").startswith("running"), WAIT_S)
    status = browser.wait_for(
        lambda: browser.text("trial-status").startswith("done") and browser.text("trial-status"),
        WAIT_S,
        "the trial to end",
    )
    assert "/ 8 lab s" in status and "successes" in status, status
    trial = panel.session.state["trial"]
    # its last sample within a second of the end (a busy machine's camera lags a frame or two)
    assert trial["t_s"] >= 7.0 and trial["samples"] >= 5
    out = Path(trial["out"])
    assert out.parent == tmp_path / "trials"
    for name in ("trajectory.parquet", "trial.rrd", "summary.json"):
        assert (out / name).exists(), name
    assert json.loads((out / "summary.json").read_text())["successes"] == trial["successes"]
    assert load_registry().get("cpvm").program.sha256 == panel.lab.robots[0].program_hash


def test_a_matched_trial_shows_its_headline_and_opens_its_report(panel, browser):
    spec = panel.session.trials_out / "match.toml"
    spec.parent.mkdir()
    spec.write_text(
        f'program = "cpvm"\nduration_s = 8\nsample_hz = 4\nseed = 1\n[robots]\ncount = {ROBOTS}\n'
    )
    browser.open_panel(panel.url)
    browser.fill("trial-spec", spec)
    browser.fill("match-runs", 3)
    browser.click("btn-match")
    status = browser.wait_for(
        lambda: browser.text("trial-status").startswith("done") and browser.text("trial-status"),
        2 * WAIT_S,
        "the matched trial to end",
    )
    trial = panel.session.state["trial"]
    assert f"matched trial: {trial['headline'].upper()}" in status, status
    out = Path(trial["out"])
    data = json.loads((out / "match.json").read_text())
    assert data["headline"] == trial["headline"] and data["trial"]["ensemble_runs"] == 3
    assert (out / "real" / "trajectory.parquet").exists()
    link = browser.driver.find_element("id", "trial-report")
    assert link.is_displayed()
    browser.driver.get(link.get_attribute("href"))  # the report, as the link opens it
    assert f"matched trial: {trial['headline']}".lower() in browser.driver.page_source.lower()
    loaded = browser.js(
        "return Array.from(document.images).map((i) => i.complete && i.naturalWidth > 0)"
    )
    assert len(loaded) == 5 and all(loaded), loaded  # every figure served beside it

"""Debian's headless chromium driven by selenium, for the panel's browser tests.

The tests are skipped, with one reason, where the browser, its driver or selenium is missing
(``.ci/run`` installs chromium and chromium-driver where it can). Nothing is downloaded: the
driver and the browser are named, so selenium looks for neither.
"""

from __future__ import annotations

import importlib.util
import shutil
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")
FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--window-size=1500,1000",
)


def missing() -> str | None:
    """Why the browser tests cannot run here, or None."""
    if not (CHROMIUM.exists() and CHROMEDRIVER.exists()):
        return f"no headless browser: {CHROMIUM} and {CHROMEDRIVER} (apt-get install chromium chromium-driver)"
    if importlib.util.find_spec("selenium") is None:
        return "selenium is not installed (pip install -e '.[test]')"
    return None


class Browser:
    """One chromium with a fresh profile; ``close()`` ends it and removes the profile."""

    def __init__(self) -> None:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service

        self.profile = Path(tempfile.mkdtemp(prefix="panel-chromium-"))
        options = webdriver.ChromeOptions()
        options.binary_location = str(CHROMIUM)
        for flag in (*FLAGS, f"--user-data-dir={self.profile}"):
            options.add_argument(flag)
        self.driver = webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=options)

    def close(self) -> None:
        try:
            self.driver.quit()
        finally:
            shutil.rmtree(self.profile, ignore_errors=True)

    # ----- helpers ---------------------------------------------------------------------
    def js(self, script: str, *args):
        return self.driver.execute_script(script, *args)

    def click(self, element_id: str) -> None:
        self.driver.find_element("id", element_id).click()

    def fill(self, element_id: str, value) -> None:
        element = self.driver.find_element("id", element_id)
        element.clear()
        element.send_keys(str(value))

    def text(self, element_id: str) -> str:
        return self.driver.find_element("id", element_id).text

    def wait_for(self, condition: Callable[[], object], timeout_s: float = 30.0, what: str = ""):
        """Poll ``condition()`` until it is truthy; its value, or AssertionError after the timeout."""
        deadline = time.monotonic() + timeout_s
        while True:
            value = condition()
            if value:
                return value
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out waiting for {what or condition}")
            time.sleep(0.05)

    def open_panel(self, url: str) -> None:
        """Open the panel and wait until its state arrived and a button is ready."""
        self.driver.get(url)
        self.wait_for(
            lambda: self.js("return window.kilostationPanel && window.kilostationPanel.state"),
            what="the panel's state",
        )
        self.wait_for(
            lambda: not self.driver.find_element("id", "btn-run").get_attribute("disabled"),
            what="the Run button to be enabled",
        )

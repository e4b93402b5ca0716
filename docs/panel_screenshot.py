"""Make docs/panel.png: the panel on a virtual lab, robots running, taken by headless chromium.

    python docs/panel_screenshot.py [docs/panel.png]

Needs Debian's chromium and chromium-driver (/usr/bin/chromium, /usr/bin/chromedriver) and
selenium; nothing is downloaded.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
from selenium import webdriver
from selenium.webdriver.chrome.service import Service

from sim_backend.programs import load_registry
from sim_backend.virtual_lab.lab import LiveLabConfig, VirtualLab
from station.apps.panel.connect import Connector
from station.apps.panel.server import PanelServer
from station.apps.panel.session import PanelSession
from station.apps.panel.view import ViewPump
from station.backend import read_swarm

WIDTH, HEIGHT = 1500, 960
SHOWN_WIDTH = 1200  # px of the PNG in the README


def main(out: Path) -> None:
    with VirtualLab(LiveLabConfig(robots=8, time_scale=4.0, seed=11)) as lab:
        folder = Path(tempfile.mkdtemp())
        session = PanelSession(
            Connector(read_swarm("virtual", lab=lab.lab_file()), load_registry()), trials_out=folder
        )
        session.connect()
        server = PanelServer(session, port=0)
        server.start()
        session.start()
        view = ViewPump(session)
        view.start()
        options = webdriver.ChromeOptions()
        options.binary_location = "/usr/bin/chromium"
        for flag in (
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            f"--window-size={WIDTH},{HEIGHT}",
            f"--user-data-dir={folder / 'chromium'}",
        ):
            options.add_argument(flag)
        driver = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=options)
        try:
            driver.get(server.url)
            time.sleep(3)
            driver.find_element("id", "btn-upload").click()
            time.sleep(4)
            driver.find_element("id", "keep").click()
            driver.find_element("id", "btn-run").click()
            time.sleep(12)
            png = driver.get_screenshot_as_png()
        finally:
            driver.quit()
            view.close()
            session.close("the screenshot is taken")
            server.close()
    image = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    scale = SHOWN_WIDTH / image.shape[1]
    small = cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    cv2.imwrite(str(out), small, [cv2.IMWRITE_PNG_COMPRESSION, 9])
    print(f"wrote {out} ({out.stat().st_size // 1024} KiB)")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).with_name("panel.png"))

"""A panel served on 127.0.0.1 over a virtual lab running faster than real time."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import pytest

from sim_backend.programs import load_registry
from sim_backend.virtual_lab.lab import LiveLabConfig, VirtualLab
from station.apps.panel.connect import Connector
from station.apps.panel.server import PanelServer
from station.apps.panel.session import PanelSession
from station.apps.panel.view import ViewPump
from station.backend import read_swarm

ROBOTS = 4
SCALE = 10.0  # 130 ms of upload pacing is 13 wall ms: a busy machine keeps it
GRACE_S = 1.0


@dataclass
class Panel:
    """A running panel and the lab behind it (which the test may inspect; the panel may not)."""

    lab: VirtualLab
    session: PanelSession
    server: PanelServer
    view: ViewPump
    notes: list[str]

    @property
    def url(self) -> str:
        return self.server.url

    def close(self) -> None:
        self.view.close()
        self.session.close("the test ended")
        self.server.close()
        self.lab.close()


def open_panel(tmp_path, *, token: str | None = None, scale: float = SCALE) -> Panel:
    """A lab of ROBOTS robots at ``scale`` and a panel on it (closed by ``Panel.close``)."""
    lab = VirtualLab(LiveLabConfig(robots=ROBOTS, time_scale=scale, seed=7))
    notes: list[str] = []
    try:
        connector = Connector(read_swarm("virtual", lab=lab.lab_file()), load_registry())
        session = PanelSession(connector, trials_out=tmp_path / "trials", echo=notes.append)
        session.connect()
        server = PanelServer(session, port=0, grace_s=GRACE_S, token=token, notify=notes.append)
        server.start()
        session.start()
        view = ViewPump(session)
        view.start()
    except BaseException:
        lab.close()
        raise
    return Panel(lab, session, server, view, notes)


@pytest.fixture
def panel(tmp_path, warm_kernels) -> Iterator[Panel]:
    made = open_panel(tmp_path)
    yield made
    made.close()

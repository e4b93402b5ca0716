"""Fixtures shared by the station's tests."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def warm_kernels() -> None:
    """Load the swarm's compiled kernels once, before any timed lab runs (the first program
    start in a process loads them, holding the interpreter for about a second)."""
    from sim_backend.programs import load_registry
    from sim_backend.world.config import WorldConfig
    from station.backend.sim import SimBackend

    with SimBackend(WorldConfig(robots=2), notify=lambda text: None) as backend:
        backend.upload(load_registry().get("cpvm").program)
        backend.run(1.0)

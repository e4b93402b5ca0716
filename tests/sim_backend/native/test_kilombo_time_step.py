"""A kilombo.json whose time step is one tick (1/31 s, the thesis's) runs C programs: each
step is one loop per kilo_tick, as in Kilombo; other time steps are refused with the reason."""

from __future__ import annotations

import json

import pytest

from sim_backend.native import NativeController
from sim_backend.world.errors import WorldRunError
from sim_backend.world.kilombo import load_kilombo
from sim_backend.world.world import World
from station.apps.cli import main
from tests.sim_backend.native.helpers import program
from tests.sim_backend.native.test_runtime import lines_by_robot

TWO_BOTS = {
    "bot_states": [
        {"ID": 0, "x_position": 0.0, "y_position": 0.0, "direction": 0.0},
        {"ID": 1, "x_position": 50.0, "y_position": 0.0, "direction": 0.0},
    ]
}


def kilombo_files(tmp_path, time_step: float, **more) -> tuple[str, str]:
    settings = tmp_path / "kilombo.json"
    settings.write_text(json.dumps({"randSeed": 3, "timeStep": time_step, **more}))
    bots = tmp_path / "bots.json"
    bots.write_text(json.dumps(TWO_BOTS))
    return str(settings), str(bots)


def test_a_one_tick_kilombo_file_runs_a_c_program_with_kilombos_message_order(tmp_path):
    """A message goes out at the end of the step whose tick reaches the slot, with what that
    step's loop left, and is heard before the next loops; message_tx_success() follows."""
    settings, bots = kilombo_files(tmp_path, 1 / 31, distanceNoise=0)
    world = World(load_kilombo(settings, bots=bots).world, runs=1)
    controller = NativeController(program("chat.c"), {"BAD_CRC": 0})
    world.attach(controller)
    world.run(50)
    assert world.steps == 50 and world.rules.period_ticks == 15
    out = lines_by_robot(controller)
    for i in range(2):
        slots = [t for t in range(49) if (t - int(world.phase[0, i])) % 15 == 0]
        sent = [line for line in out[(0, i)] if line.startswith("sent")]
        assert sent == [f"sent {k + 1} at {t + 1}" for k, t in enumerate(slots)]
        heard = [line.split() for line in out[(0, 1 - i)] if line.startswith("heard")]
        assert [(h[1], h[-2]) for h in heard] == [(str(i), "50")] * len(slots)


def test_a_kilombo_file_of_another_time_step_is_refused_for_c_programs(tmp_path):
    settings, bots = kilombo_files(tmp_path, 0.02)
    world = World(load_kilombo(settings, bots=bots).world, runs=1)
    with pytest.raises(WorldRunError, match=r"time_step_s = 0.02 is 0.62 ticks per step"):
        world.attach(NativeController(program("chat.c"), {"BAD_CRC": 0}))


def test_swarm_study_takes_a_c_program_with_a_one_tick_kilombo_file(tmp_path, capsys):
    settings, _ = kilombo_files(tmp_path, 1 / 31, nBots=4, simulationTime=4)
    args = ["swarm-study", "--kilombo", settings, "--program", str(program("chat.c")), "--runs", "1"]  # fmt: skip
    assert main([*args, "--out", str(tmp_path / "one-tick")]) == 0
    capsys.readouterr()
    other, _ = kilombo_files(tmp_path, 0.02, nBots=4, simulationTime=4)
    assert main([*args[:2], other, *args[3:], "--out", str(tmp_path / "other")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "0.62 kilo_ticks per step" in err
    assert "Traceback" not in err and not (tmp_path / "other").exists()

"""The simulated backend beyond the conformance script: kilolib's states, its clocks, tracking."""

from __future__ import annotations

import numpy as np
import pytest

from ohc_protocol.calib import CalibMode, CalibPayload
from sim_backend.programs import load_registry
from sim_backend.virtual_lab.states import STATE_NAMES
from sim_backend.world.config import WorldConfig
from station.backend import BackendError, Observation
from station.backend.sim import SimBackend
from vision_tracker.tracker import SEEN

pytestmark = pytest.mark.usefixtures("warm_kernels")


def states(backend: SimBackend) -> set[str]:
    return {STATE_NAMES[c] for c in backend.live.swarm.state}


def test_sleeping_robots_hear_wakeup_only_in_their_listening_windows():
    with SimBackend(WorldConfig(robots=4, seed=1)) as backend:
        backend.sleep(0.5)
        assert states(backend) == {"SLEEPING"}
        backend.clock.wait(1.0)
        backend.wakeup(2.0)  # over before anyone listens (8 s after falling asleep)
        assert states(backend) == {"SLEEPING"}
        backend.wakeup(6.0)  # covers the first window: every robot wakes
        assert states(backend) == {"IDLE"}


def test_calibration_moves_robots_and_save_returns_them_to_idle():
    with SimBackend(WorldConfig(robots=3, seed=2)) as backend:
        start = next(iter(backend.observe(0.0)))
        backend.calibrate(CalibPayload(CalibMode.TURN_LEFT, turn_left=70), 2.0)
        assert states(backend) == {"MOVING"}
        turned = next(iter(backend.observe(0.0)))
        assert np.all(np.abs(turned.theta_rad - start.theta_rad) > 0.1)
        backend.calibrate(CalibPayload(CalibMode.SAVE), 0.5)
        assert states(backend) == {"IDLE"}
        assert (backend.live.swarm.eeprom[:, 0x05] == 70).all()  # kilolib's turn-left address


def test_user_messages_reach_every_robot():
    with SimBackend(WorldConfig(robots=3, seed=2)) as backend:
        backend.send_message(7, b"hello", single=True)
        assert (backend.live.swarm.messages_received == 1).all()
        assert bytes(backend.live.swarm.last_message[0, :5]) == b"hello"


def test_unpaced_observations_come_on_the_world_s_ticks_at_the_asked_interval():
    with SimBackend(WorldConfig(robots=5, seed=3)) as backend:
        backend.upload(load_registry().get("pvm").program)
        backend.run(0.0)
        batches = list(backend.observe(2.0, every_s=4 / 31))
        assert [b.tick for b in batches] == [*range(0, 61, 4), 62]
        assert all(isinstance(b, Observation) and (b.state == SEEN).all() for b in batches)
        assert batches[-1].t_s == pytest.approx(2.0) == backend.clock.now()
        assert batches[-1].program_states[-1] == "success" and batches[-1].light.dtype == np.int16


def test_a_paced_backend_follows_its_lab_clock():
    with SimBackend(WorldConfig(robots=3, seed=4), paced=True, time_scale=50.0) as backend:
        start = backend.clock.now()
        batches = list(backend.observe(2.0))
        assert 18 <= len(batches) <= 21  # 10 per lab second
        assert batches[0].t_s >= start - 1 / 31 and batches[-1].t_s <= backend.clock.now()
        assert backend.live.t_s <= backend.clock.now()
        backend.run(1.0)
        after = list(backend.observe(1.0))[-1]
        assert states(backend) == {"RUNNING"}  # kilolib runs, but an erased flash does nothing
        assert np.array_equal(after.x_mm, batches[-1].x_mm)


def test_tracked_observations_come_through_the_camera_near_the_true_poses():
    with SimBackend(WorldConfig(robots=4, seed=5), tracked=True) as backend:
        backend.upload(load_registry().get("cpvm").program)
        backend.run(1.0)
        for batch in backend.observe(2.0, every_s=0.5):
            x, y, _ = backend.live.poses()
            order = np.argsort(batch.uid)
            assert batch.tracked and sorted(batch.uid.tolist()) == [1, 2, 3, 4]
            error = np.hypot(batch.x_mm[order] - x, batch.y_mm[order] - y)
            assert error.max() < 3.0
            assert batch.program_state is not None and len(batch.light) == 4


def test_bad_options_are_refused():
    with pytest.raises(BackendError, match="poses must be"):
        SimBackend(WorldConfig(robots=3), poses=np.zeros((2, 3)))
    with pytest.raises(BackendError, match="camera_fps"):
        SimBackend(WorldConfig(robots=3), camera_fps=0)
    with pytest.raises(BackendError, match="time scale"):
        SimBackend(WorldConfig(robots=3), paced=True, time_scale=-1)

"""One conformance suite for every backend: the same script, the same answers in kind.

``sim`` is the simulated world; ``virtual`` the real backend on a virtual lab it starts
itself; ``real`` the real backend pointed explicitly at a virtual lab's pty and HTTP camera
stream, with a roster file and an arena calibration made here. The virtual lab runs 5
times faster than real time, so each backend's script takes seconds.
"""

from __future__ import annotations

import gc
import warnings
from collections.abc import Callable
from dataclasses import dataclass, fields

import numpy as np
import pytest

from ohc_protocol.calib import calib_turn_left
from sim_backend.programs import load_registry
from sim_backend.virtual_lab.lab import LiveLabConfig, VirtualLab
from sim_backend.virtual_lab.states import STATE_NAMES
from sim_backend.world.config import WorldConfig
from station.backend import Backend, BackendError, PoseBatch, open_backend
from station.backend.real import RealBackend, VirtualBackend
from station.backend.sim import SimBackend
from tests.station.labs import roster_and_calibration
from vision_tracker.tracker import LOST, PREDICTED, SEEN

pytestmark = pytest.mark.usefixtures("warm_kernels")

ROBOTS = 6
SCALE = 5.0
SEED = 3
MOVED_MM = 5.0  # some robot gets at least this far in 5 lab s of running
STILL_MM = 2.0  # no robot drifts farther than this in 3 lab s of pause (tracking jitter)
KINDS = ("sim", "virtual", "real")


@dataclass
class Rig:
    """A backend under test and what the test may know that the station does not."""

    backend: Backend
    kilolib_states: Callable[[], list[str]]
    notes: list[str]
    cleanup: Callable[[], None]


def lab_options() -> dict:
    return {"robots": ROBOTS, "time_scale": SCALE, "seed": SEED}


def make_rig(kind: str, tmp_path) -> Rig:
    """A fresh backend of ``kind`` with its lab (if any)."""
    notes: list[str] = []
    if kind == "sim":
        backend = SimBackend(WorldConfig(robots=ROBOTS, seed=SEED), notify=notes.append)
        swarm = backend.live.swarm
        return Rig(backend, lambda: [STATE_NAMES[c] for c in swarm.state], notes, lambda: None)
    if kind == "virtual":
        backend = VirtualBackend(lab_options=lab_options(), notify=notes.append)
        lab = backend.lab
        return Rig(backend, lambda: [r.state for r in lab.robots], notes, lab.close)
    lab = VirtualLab(LiveLabConfig(**lab_options()))
    try:
        roster_path, calibration = roster_and_calibration(lab, tmp_path)
        backend = RealBackend(
            lab.port,
            lab.camera_url,
            calibration=calibration,
            roster=roster_path,
            time_scale=SCALE,
            real_robots=False,  # the lab's robots run the stand-in images of the tests
            notify=notes.append,
        )
    except BaseException:
        lab.close()
        raise
    return Rig(backend, lambda: [r.state for r in lab.robots], notes, lab.close)


@pytest.fixture(params=KINDS)
def kind(request) -> str:
    return request.param


@pytest.fixture
def rig(kind, tmp_path):
    made = make_rig(kind, tmp_path)
    yield made
    made.backend.close()
    made.cleanup()


def positions(batch: PoseBatch) -> dict[int, np.ndarray]:
    """uid -> (x, y) of the robots with a known pose."""
    known = np.isfinite(batch.x_mm)
    return {
        int(u): np.array([x, y])
        for u, x, y in zip(batch.uid[known], batch.x_mm[known], batch.y_mm[known], strict=True)
    }


def largest_move(batches: list[PoseBatch]) -> float:
    """The farthest any robot got between where it was first and last known (mm); a busy
    machine's first frames may come before the tracker knows every robot."""
    first: dict[int, np.ndarray] = {}
    last: dict[int, np.ndarray] = {}
    for batch in batches:
        known = positions(batch)
        first = known | first  # the earliest known pose wins
        last |= known
    assert first, "no robot's pose was known in any observation"
    return max(np.hypot(*(last[u] - first[u])) for u in first)


def check_kind(backend: Backend, batches: list[PoseBatch], start: float, duration: float) -> None:
    """What every backend's observations share: fields, uids, states, increasing lab times."""
    assert len(batches) >= 2, f"{len(batches)} observations"
    names = {f.name for f in fields(PoseBatch)}
    times = [b.t_s for b in batches]
    assert all(b > a for a, b in zip(times, times[1:], strict=False))
    assert start - 1e-9 <= times[0] and times[-1] <= start + duration + 1e-9
    for batch in batches:
        assert isinstance(batch, PoseBatch) and names <= {f.name for f in fields(batch)}
        n = len(batch.uid)
        assert all(len(getattr(batch, f)) == n for f in ("x_mm", "y_mm", "theta_rad", "state"))
        assert set(batch.uid.tolist()) <= set(backend.uids)
        assert set(batch.state.tolist()) <= {SEEN, PREDICTED, LOST}
        assert np.isfinite(batch.x_mm[batch.state != LOST]).all()
    assert set(batches[-1].uid.tolist()) == set(backend.uids)


class TestBackendConformance:
    """The same script and the same base behaviours on every backend."""

    def test_upload_run_move_pause_still_wakeup_stop(self, rig):
        backend = rig.backend
        assert len(backend.uids) == ROBOTS
        program = load_registry().get("s-cpvm").program
        result = backend.upload(program)
        assert result.program == "s-cpvm" and result.page_count == program.page_count
        assert result.controller is not None and result.controller.startswith("s-cpvm")
        backend.run(1.0)
        assert set(rig.kilolib_states()) == {"RUNNING"}
        start = backend.clock.now()
        running = list(backend.observe(5.0))
        check_kind(backend, running, start, 5.0)
        assert largest_move(running) > MOVED_MM
        backend.pause(1.0)
        assert set(rig.kilolib_states()) == {"IDLE"}
        start = backend.clock.now()
        paused = list(backend.observe(3.0))
        check_kind(backend, paused, start, 3.0)
        assert largest_move(paused) < STILL_MM
        backend.wakeup(1.0)
        backend.stop_broadcast()
        assert set(rig.kilolib_states()) == {"IDLE"}
        assert backend.clock.now() >= start + 4.0 - 1e-9  # 3 s observed, 1 s of wakeup

    def test_bootload_and_the_ohc_led_and_every_command_told_as_it_goes_out(self, rig, kind):
        backend = rig.backend
        sent: list[str] = []
        backend.on_send = sent.append
        backend.bootload(1.0)
        assert set(rig.kilolib_states()) == {"BOOTLOADER"}
        if kind == "sim":
            assert backend.port is None
            with pytest.raises(BackendError, match="the sim backend has no overhead controller"):
                backend.toggle_led()
        else:
            backend.toggle_led()
        program = load_registry().get("cpvm").program
        result = backend.upload(program, cancel=lambda: True)
        assert result.ended_by == ("selected" if kind == "sim" else "cancel")
        per_pass = program.page_count + 1  # the size packet and every page
        assert backend.upload_steps(program, passes=2) == (0 if kind == "sim" else 1 + 2 * per_pass)
        backend.calibrate(calib_turn_left(66), 0.5)
        backend.send_message(5, b"\x01\x02", single=True)
        backend.stop_broadcast()
        led = [] if kind == "sim" else ["LEDTOGGLE (the OHC's own LED)"]
        assert sent == [
            "BOOT (bootload) for 1 s, then STOP",
            *led,
            f"upload cpvm: {program.page_count} pages (sha256 {program.sha256[:12]}), the default passes",
            "CALIB TURN_LEFT data 02 00 00 42 00 00 00 00 00 for 0.5 s, then STOP",
            "message type 5 data 01 02 00 00 00 00 00 00 00, once",
            "STOP",
        ]

    def test_the_camera_view_is_the_latest_frame_and_the_robots_in_it(self, rig, kind):
        backend = rig.backend
        if kind == "sim":  # an untracked simulator films nothing
            assert backend.camera_view() is None
            return
        list(backend.observe(1.0))  # frames have come
        view = backend.camera_view()
        width, height = view.calibration.image_size
        assert view.image.shape == (height, width) and view.image.dtype == np.uint8
        assert set(view.poses.uid.tolist()) == set(backend.uids)
        assert view.t_s <= backend.clock.now()
        pixels = view.calibration.to_pixels(np.column_stack([view.poses.x_mm, view.poses.y_mm]))
        assert ((pixels >= 0) & (pixels < [width, height])).all()

    def test_observe_thins_to_the_interval_asked(self, rig):
        backend = rig.backend
        start = backend.clock.now()
        batches = list(backend.observe(4.0, every_s=1.0))
        check_kind(backend, batches, start, 4.0)
        gaps = np.diff([b.t_s for b in batches])
        assert len(batches) <= 6 and (gaps >= 0.7).all()

    def test_close_is_idempotent_and_refuses_what_comes_after(self, rig):
        backend = rig.backend
        backend.close()
        backend.close()
        assert backend.closed
        for operation in (
            lambda: backend.run(),
            lambda: backend.stop_broadcast(),
            lambda: backend.observe(1.0),
            lambda: backend.upload(load_registry().get("pvm").program),
        ):
            with pytest.raises(BackendError, match=f"the {backend.name} backend is closed"):
                operation()

    def test_safe_stop_on_an_exception_inside_with(self, rig):
        backend = rig.backend
        with pytest.raises(RuntimeError, match="boom"), backend:
            backend.upload(load_registry().get("cpvm").program)
            backend.run(1.0)
            assert set(rig.kilolib_states()) == {"RUNNING"}
            raise RuntimeError("boom")
        assert backend.closed
        assert set(rig.kilolib_states()) == {"IDLE"}
        assert any(note.startswith("safe stop (error: boom)") for note in rig.notes)

    def test_a_backend_never_closed_warns(self, kind, tmp_path):
        made = make_rig(kind, tmp_path)
        name = type(made.backend).__name__
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            made.backend = None
            gc.collect()
        made.cleanup()
        assert any(
            issubclass(w.category, ResourceWarning) and f"{name} was never closed" in str(w.message)
            for w in caught
        )


def test_an_unknown_backend_name_says_which_was_meant():
    with pytest.raises(BackendError, match="unknown backend 'virtaul'; did you mean 'virtual'"):
        open_backend("virtaul")
    with pytest.raises(BackendError, match="sim backend: got an unexpected keyword argument"):
        open_backend("sim", robots=3)

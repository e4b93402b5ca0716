"""The simulated backend: the Kilobot world behind the controller interface.

The swarm is a ``LiveWorld`` (sim_backend.virtual_lab.live): every robot follows kilolib's
state machine, so run, pause, sleep, wakeup, reset and calibrate behave exactly as they do
for the virtual lab's robots. Messages are delivered directly to every robot, repeated every
10 ms while a broadcast lasts, as the OHC repeats them. An upload writes the image into every
robot's flash, as a completed upload leaves it; RUNNING robots then run the controller of
the registered program with that image's hash, and an unknown image runs nothing (the
backend says so). ``observe`` yields the world's poses at a camera rate, or, with
``tracked=True``, what the virtual camera and the tracker make of them.

``profiles`` (a lab folder) makes the robots the measured ones: the lab's robot profiles give
their motors, their IR response and reception, and the values and tables in their EEPROM
(``calibration.sim_profiles``); the uids are the profiles' unless given.
``physical=True`` makes the robots the virtual lab's physical ones: hidden per-robot truths
(motors, drift, senses) drawn from the world's seed (``backend.truths``, for tests), and the
factory EEPROMs the virtual OHC's robots have. A tracked backend films the robots with the
``tags`` stuck on them and tracks them by a ``roster`` (tag -> uid; default: the tags on the
robots with their uids), as the real backend does: a roster of tags alone (uid = tag) follows
robots whose uids are not known yet. ``tag_offsets_deg`` says how each tag was stuck on its
robot (robot heading = tag heading + offset, as a roster's heading offset; default 0).

Time: unpaced (the default) the clock is the world's own: ``now()`` is the world's time and
every wait advances the world, as fast as it computes. ``paced=True`` runs the world on a
``LabClock`` (``time_scale`` times real time), advanced to the clock whenever it is looked at.
One lock guards the world, so a paced backend may be watched (``camera_view``, ``observe``)
from one thread while another drives it.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ohc_protocol.clock import LabClock
from ohc_protocol.messages import Message
from ohc_protocol.program import Program
from sim_backend.errors import SimError
from sim_backend.programs import ProgramRegistry, load_registry
from sim_backend.virtual_lab.camera import ArenaScene, CameraModel, Imaging, VirtualCamera
from sim_backend.virtual_lab.camera import RobotPoses as CameraScene
from sim_backend.virtual_lab.debug_pty import DebugPty, wire
from sim_backend.virtual_lab.live import LiveWorld
from sim_backend.virtual_lab.states import SLEEPING
from sim_backend.virtual_lab.swarm import Swarm
from sim_backend.virtual_lab.truths import PhysicalTruths, draw_truths
from sim_backend.world.config import TICKS_PER_SECOND, WorldConfig
from station.backend import (
    Backend,
    BackendError,
    CameraView,
    Observation,
    UploadResult,
    did_you_mean,
)
from station.backend.camera import arena_from_image
from vision_tracker.arena import ArenaCalibration, ArenaLayout
from vision_tracker.frames import Frame
from vision_tracker.pipeline import TrackingPipeline
from vision_tracker.roster import Roster
from vision_tracker.tag_detector import DETECTORS, DetectorConfig
from vision_tracker.tracker import SEEN

IR_REPEAT_S = 0.01  # the OHC repeats a broadcast message every 10 ms
DEFAULT_CAMERA_FPS = 10.0
PACED_POLL_S = 0.02  # wall seconds between world updates while a paced backend waits
CHUNK_S = 1.0  # lab seconds an unpaced wait advances between two looks at ``cancel``


class WorldClock(LabClock):
    """Lab seconds that pass only as the simulated world advances: every wait advances it."""

    def __init__(self, now: Callable[[], float], advance_to: Callable[[float], None]) -> None:
        super().__init__(1.0)
        self._now = now
        self._advance_to = advance_to

    def __repr__(self) -> str:
        return f"WorldClock(now={self.now():.3f})"

    def now(self) -> float:
        """The world's time (lab s)."""
        return self._now()

    def lab_at(self, wall_monotonic_s: float) -> float:
        """The world's time: the wall clock does not move it."""
        return self._now()

    def wall_seconds(self, lab_seconds: float) -> float:
        """No wall time: the world runs as fast as it computes."""
        return 0.0

    def sleep(self, seconds: float) -> None:
        """Advance the world by ``seconds``."""
        self.wait(seconds)

    def wait(self, seconds: float, cancel=None) -> bool:
        """Advance the world by ``seconds``; False if ``cancel()`` turned true first."""
        return self.wait_until(self.now() + max(0.0, seconds), cancel)

    def wait_until(self, lab_deadline_s: float, cancel=None) -> bool:
        """Advance the world to ``lab_deadline_s``, looking at ``cancel`` every lab second."""
        while self.now() < lab_deadline_s:
            if cancel is not None and cancel():
                return False
            self._advance_to(min(lab_deadline_s, self.now() + CHUNK_S))
        return not (cancel is not None and cancel())


class SimBackend(Backend):
    """A simulated swarm: ``world`` (robots, arena, field, formation, disturbances, seed),
    ``uids`` (default 1..robots), explicit ``poses`` (robots, 3: x_mm, y_mm, theta_rad),
    the program ``registry``, ``controller_options`` for every program's simulator
    controller, the clock (``paced``, ``time_scale``), the camera rate ``camera_fps`` and
    ``tracked`` (observations through the virtual ``camera`` with ``imaging`` and the tracker,
    whose tag ``detector`` is aruco, apriltag3 or auto; ``tags`` on the robots, default
    0..robots-1, and the tracker's ``roster``), ``physical`` (robots with the virtual lab's
    hidden truths) and ``profiles`` (robots as a lab measured them; see the module docstring).
    """

    name = "sim"

    def __init__(
        self,
        world: WorldConfig | None = None,
        *,
        uids: Sequence[int] | None = None,
        poses: np.ndarray | None = None,
        registry: ProgramRegistry | None = None,
        controller_options: Mapping[str, Any] | None = None,
        paced: bool = False,
        time_scale: float = 1.0,
        camera_fps: float = DEFAULT_CAMERA_FPS,
        tracked: bool = False,
        camera: CameraModel | None = None,
        imaging: Imaging | None = None,
        detector: str = "auto",
        tags: Sequence[int] | None = None,
        roster: Roster | None = None,
        tag_offsets_deg: Sequence[float] | None = None,
        physical: bool = False,
        profiles: str | Path | None = None,
        notify: Callable[[str], None] | None = None,
    ) -> None:
        world = world or WorldConfig()
        measured = _load_profiles(profiles)
        if measured is not None and uids is None:
            uids = sorted(measured)
        uid_list = list(range(1, world.robots + 1)) if uids is None else [int(u) for u in uids]
        if not (isinstance(camera_fps, int | float) and 0 < camera_fps <= 1000):
            raise BackendError(f"sim backend: camera_fps must be in (0, 1000], got {camera_fps!r}")
        if not tracked and (tags, roster, tag_offsets_deg) != (None, None, None):
            raise BackendError("sim backend: tags, a roster and tag offsets need tracked=True")
        self._registry = _with_options(registry or load_registry(), controller_options or {})
        self._lock = threading.RLock()  # the world: one thread at a time advances or reads it
        self._view: CameraView | None = None
        if physical and measured is not None:
            raise BackendError("sim backend: physical robots or measured profiles, not both")
        swarm, self.truths = _physical_swarm(uid_list, world.seed) if physical else (None, None)
        if measured is not None:
            swarm, self.truths = _measured_swarm(measured, uid_list, world.seed)
        self._live = LiveWorld(
            world,
            uid_list,
            self._registry,
            poses=_checked_poses(poses, len(uid_list)),
            truths=self.truths,
            seed=world.seed,
            swarm=swarm,
        )
        self._uid_array = np.asarray(uid_list, dtype=np.int64)
        self._now = 0.0
        self._repeating: bytes | None = None
        self._next_repeat = math.inf
        self._everyone = np.ones(len(uid_list), dtype=bool)
        self._program_states: tuple[str, ...] = ()
        self.paced = bool(paced)
        self.camera_fps = float(camera_fps)
        try:
            clock = LabClock(time_scale) if paced else WorldClock(self._world_now, self._advance_to)
        except ValueError as error:
            raise BackendError(f"sim backend: {error}") from None
        super().__init__(clock=clock, notify=notify)
        self._debug: DebugPty | None = None
        self._tracking = (
            _TrackedView(self, camera, imaging, world, detector, tags, roster, tag_offsets_deg)
            if tracked
            else None
        )

    # ----- time --------------------------------------------------------------------------
    def _world_now(self) -> float:
        return self._now

    def _advance_to(self, t_s: float) -> None:
        """Run the world to lab time ``t_s``, delivering the repeated broadcast on the way."""
        with self._lock:
            while self._repeating is not None and self._next_repeat <= t_s:
                self._deliver(self._repeating, self._next_repeat)
                self._next_repeat += IR_REPEAT_S
            self._advance_world(t_s)
            self._now = max(self._now, t_s)

    def _advance_world(self, t_s: float) -> None:
        """Step the world to ``t_s``; sleeping robots' listening windows open and close on the way."""
        live, swarm = self._live, self._live.swarm
        if not (swarm.state == SLEEPING).any():
            live.advance_to(t_s)
            return
        target = math.floor(t_s * TICKS_PER_SECOND + 1e-9)
        for tick in range(live.tick + 1, target + 1):
            live.advance_to(tick / TICKS_PER_SECOND)
            swarm.update_sleep(tick / TICKS_PER_SECOND, carrier=False)
        swarm.update_sleep(t_s, carrier=False)

    def _deliver(self, raw: bytes, t_s: float) -> None:
        """Every robot that listens at ``t_s`` hears the 12-byte message ``raw``."""
        self._advance_world(t_s)
        swarm = self._live.swarm
        swarm.update_sleep(t_s, carrier=True)
        self._live.receive(raw, swarm.listening(t_s) & self._everyone, t_s)

    def _sync(self) -> None:
        """Bring a paced world up to its clock."""
        if self.paced:
            self._advance_to(self.clock.now())

    def _pass(self, duration_s: float) -> None:
        """Let ``duration_s`` lab seconds pass (the world follows)."""
        self._until(self.clock.now() + duration_s)

    def _until(self, t_s: float) -> None:
        """Let lab time reach ``t_s``: advance the world, or wait for the clock and follow it."""
        if not self.paced:
            self._advance_to(t_s)
            return
        while True:
            self._sync()
            remaining = self.clock.wall_seconds(t_s - self.clock.now())
            if remaining <= 0:
                self._advance_to(t_s)
                return
            time.sleep(min(remaining, PACED_POLL_S))

    # ----- what the base class asks for ------------------------------------------------------
    def _upload(
        self, program: Program, *, passes, duration_s, max_passes, progress, cancel
    ) -> UploadResult:
        """Every robot in the OHC's reach gets the image in its flash (as a completed upload
        leaves it): those robots IDLE; the others keep what they ran."""
        with self._lock:
            self._sync()
            swarm = self._live.swarm
            image = np.frombuffer(program.padded(), dtype=np.uint8)
            reached = self._everyone.copy()
            swarm.flash[reached, : image.size] = image
            swarm.program_pages[reached] = program.page_count
            swarm.boot_completed[reached] = True
            swarm.start_program(reached)
            heard = dict(zip(self._uid_array.tolist(), reached.tolist(), strict=True))
        bundle = self._registry.by_hash(program.sha256)
        if bundle is None:
            self._program_states = ()
            self.notify(
                f"program {program.name!r}: its image ({program.sha256[:12]}...) is not a "
                "registered program, so the simulated robots run nothing (they stay idle)"
            )
        else:
            self._program_states = tuple(getattr(bundle.make_controller(), "state_names", ()))
        return UploadResult(
            program=program.name,
            page_count=program.page_count,
            passes_completed=0,
            elapsed_s=0.0,
            ended_by="selected",
            controller=None if bundle is None else f"{bundle.name} ({bundle.controller})",
            programmed={int(u): heard.get(int(u), True) for u in self._uids()},
            verified=True,
            why={
                int(u): "in the OHC's reach"
                if heard.get(int(u), True)
                else "out of the OHC's reach"
                for u in self._uids()
            },
        )

    def _upload_steps(self, program: Program, passes, duration_s) -> int:
        return 0  # the image is written at once: nothing to transmit

    def _broadcast(self, message: Message, duration_s: float, keep: bool) -> None:
        with self._lock:
            self._sync()
            self._repeating = message.to_bytes()
            self._next_repeat = self.clock.now()
        self._pass(duration_s)
        if not keep:
            self._stop_broadcast()

    def _send_once(self, message: Message) -> None:
        with self._lock:
            self._sync()
            self._deliver(message.to_bytes(), self.clock.now())

    def _stop_broadcast(self) -> None:
        with self._lock:
            self._sync()
            self._repeating = None
            self._next_repeat = math.inf

    def _observe(self, duration_s: float | None, every_s: float | None) -> Iterator[Observation]:
        interval = every_s if every_s is not None else 1.0 / self.camera_fps
        self._sync()
        start = self.clock.now()
        end = math.inf if duration_s is None else start + duration_s
        k = 0
        while True:
            due = start + k * interval
            if due > end + 1e-9:
                if k == 0 or start + (k - 1) * interval >= end - 1e-9:
                    return
                due = end  # a last sample at the very end
            self._check_open()
            self._until(due)
            with self._lock:
                observation = self._observation()
            yield observation
            if due >= end - 1e-9:
                return
            k += 1

    def _close(self) -> None:
        if self._debug is not None:
            self._debug.close()

    def _uids(self) -> tuple[int, ...]:
        if self._tracking is not None:
            return tuple(int(u) for u in self._tracking.roster.uids)
        return tuple(int(u) for u in self._uid_array)

    def _camera_view(self) -> CameraView | None:
        """Tracked: the virtual camera's frame of now (a new one once a camera period passed)."""
        tracking = self._tracking
        if tracking is None:
            return None
        with self._lock:
            self._sync()
            view = self._view
            if view is None or self._live.t_s - view.t_s >= 1.0 / self.camera_fps - 1e-9:
                poses = self._observation()
                view = CameraView(tracking.image, poses.t_s, poses, tracking.pipeline.calibration)
                self._view = view
            return view

    # ----- observations ----------------------------------------------------------------------
    def _observation(self) -> Observation:
        """What the camera sees now (the world's poses, or the tracker's) and what the world knows."""
        live = self._live
        x, y, theta = live.poses()
        t_s, tick = live.t_s, live.tick
        world = live.world
        declared = live.success()
        success_t = np.full(len(self._uid_array), np.nan)
        if declared is not None:
            done, ticks = declared
            success_t[done] = ticks[done] / TICKS_PER_SECOND
        extras = {
            "light": world.light[0].copy(),
            "program_state": world.disp[0].copy(),
            "success_t_s": success_t,
        }
        if self._tracking is not None:
            return self._tracking.observe(t_s, x, y, theta, extras, self._program_states)
        return Observation(
            t_s=t_s,
            tick=tick,
            uid=self._uid_array.copy(),
            x_mm=x,
            y_mm=y,
            theta_rad=theta,
            state=np.full(len(x), SEEN, dtype=np.int8),
            program_states=self._program_states,
            **extras,
        )

    # ----- for tests and the virtual lab's peers ---------------------------------------------
    def reach(self, uids: Sequence[int] | None) -> None:
        """Only the robots ``uids`` hear the OHC from now on (None: every robot), as when a
        user places some robots under the OHC and the others out of its range."""
        everyone = np.ones(len(self._uid_array), dtype=bool)
        with self._lock:
            self._everyone = everyone if uids is None else np.isin(self._uid_array, list(uids))

    def wire_listener(self, uid: int) -> str:
        """Wire the robot with ``uid`` to a debug-serial pty, as the virtual lab does; returns
        its path (closed with the backend)."""
        with self._lock:
            if self._debug is not None:
                self._debug.close()
            try:
                self._debug = wire(self._live, uid)
            except SimError as error:
                raise BackendError(f"sim backend: {error}") from None
            return self._debug.path

    @property
    def live(self) -> LiveWorld:
        """The simulated swarm (read it; drive it through the interface)."""
        return self._live


class _TrackedView:
    """The world filmed by the virtual camera and tracked, as the real backend sees a swarm."""

    def __init__(
        self,
        backend: SimBackend,
        camera: CameraModel | None,
        imaging: Imaging | None,
        world,
        detector: str,
        tags: Sequence[int] | None,
        roster: Roster | None,
        tag_offsets_deg: Sequence[float] | None,
    ) -> None:
        n = len(backend._uid_array)
        offsets = np.zeros(n) if tag_offsets_deg is None else np.asarray(tag_offsets_deg, float)
        if offsets.shape != (n,):
            raise BackendError(f"sim backend: tag_offsets_deg must give {n} angles, one per robot")
        self.tag_offsets_rad = np.radians(offsets)
        scene = ArenaScene(width_mm=world.arena.width_mm, height_mm=world.arena.height_mm)
        self.tags = np.arange(n, dtype=np.int64) if tags is None else np.asarray(tags, np.int64)
        if self.tags.shape != (n,) or np.unique(self.tags).size != n:
            raise BackendError(f"sim backend: tags must be {n} distinct tag ids, one per robot")
        if self.tags.min() < 0 or self.tags.max() >= min(scene.corner_tag_ids):
            raise BackendError(
                f"sim backend: robot tags are 0..{min(scene.corner_tag_ids) - 1} "
                "(higher ids mark the arena's corners)"
            )
        self.camera = VirtualCamera(
            camera or CameraModel(), scene=scene, imaging=imaging, seed=world.seed
        )
        if detector not in DETECTORS:
            raise BackendError(
                f"sim backend: unknown detector {detector!r}{did_you_mean(detector, DETECTORS)}"
            )
        config = DetectorConfig(family=scene.family, detector=detector)
        calibration = cleared_arena_calibration(self.camera, config)
        self.roster = roster or Roster.from_tags(self.tags.tolist(), backend._uid_array.tolist())
        self.pipeline = TrackingPipeline(calibration, self.roster, config)
        # Each tracked uid's robot row (for what the world knows per robot): by its tag.
        tag_order = np.argsort(self.tags)
        at = np.searchsorted(self.tags, self.roster.tags, sorter=tag_order).clip(0, n - 1)
        rows = np.where(self.tags[tag_order[at]] == self.roster.tags, tag_order[at], -1)
        self._uid_order = np.argsort(self.roster.uids)
        self._row_of_uid = rows[self._uid_order]
        self.image: np.ndarray | None = None  # the last frame rendered
        self._frames = 0

    def _rows(self, uids: np.ndarray) -> np.ndarray:
        """The robot row of each tracked uid (through its tag)."""
        sorted_uids = self.roster.uids[self._uid_order]
        return self._row_of_uid[np.searchsorted(sorted_uids, uids)]

    def observe(self, t_s, x, y, theta, extras, program_states) -> Observation:
        tag_theta = theta - self.tag_offsets_rad
        image = self.camera.render(CameraScene(x, y, tag_theta, self.tags), self._frames)
        self.image = image
        tracked = self.pipeline.process(Frame(image, t_s, self._frames))
        self._frames += 1
        poses = tracked.poses
        rows = self._rows(poses.uid)
        return Observation(
            **{f.name: getattr(poses, f.name) for f in dataclasses.fields(poses)},
            program_states=program_states,
            tracked=True,
            **{name: value[rows] for name, value in extras.items()},
        )


def _load_profiles(folder: str | Path | None):
    """A lab folder's profiles by uid (None without a folder); a bad one is a BackendError."""
    if folder is None:
        return None
    from calibration.errors import CalibrationError
    from calibration.profiles import load_profiles

    try:
        return load_profiles(folder)
    except CalibrationError as error:
        raise BackendError(f"sim backend, --profiles: {error}") from None


def _measured_swarm(profiles, uids: list[int], seed: int) -> tuple[Swarm, PhysicalTruths]:
    """Robots as their profiles describe them (a uid without a profile is refused)."""
    from calibration.sim_profiles import profiled_swarm

    missing = sorted(set(uids) - set(profiles))
    if missing:
        raise BackendError(f"sim backend: no profile for uids {missing}")
    return profiled_swarm(profiles, uids, seed)


def _physical_swarm(uids: list[int], seed: int) -> tuple[Swarm, PhysicalTruths]:
    """Robots as the virtual lab's OHC powers them on (factory EEPROMs), and their truths."""
    swarm = Swarm(np.asarray(uids), np.random.default_rng(seed), 8.0)
    return swarm, draw_truths(swarm.motor_values, seed)


def cleared_arena_calibration(
    camera: VirtualCamera, detector: DetectorConfig | None = None
) -> ArenaCalibration:
    """The arena calibrated from the virtual camera's view of the arena with no robot on it
    (as a lab calibrates before placing its robots: no tag covered), tags found by
    ``detector`` (default: the scene's family, the default detector)."""
    scene = camera.scene
    empty = CameraScene(np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0, np.int64))
    layout = ArenaLayout(
        corner_tags=scene.corner_tag_positions(), corner_tag_size_mm=scene.corner_tag_size_mm
    )
    return arena_from_image(
        camera.render(empty),
        layout=layout,
        camera_height_mm=camera.camera.height_mm,
        tag_height_mm=scene.tag_height_mm,
        detector=detector or DetectorConfig(family=scene.family),
    )


def _checked_poses(poses: np.ndarray | None, robots: int) -> np.ndarray | None:
    """Explicit poses as a (robots, 3) float array, or None; a wrong shape is refused."""
    if poses is None:
        return None
    array = np.asarray(poses, dtype=float)
    if array.shape != (robots, 3):
        raise BackendError(f"sim backend: poses must be ({robots}, 3), got {array.shape}")
    return array


def _with_options(registry: ProgramRegistry, options: Mapping[str, Any]) -> ProgramRegistry:
    """The registry, every program's simulator controller taking ``options`` on top of its own."""
    if not options:
        return registry
    return ProgramRegistry(
        dataclasses.replace(bundle, options={**bundle.options, **options}) for bundle in registry
    )

"""The live virtual lab: the virtual OHC's robots in a physical Kilobot world, filmed live.

``VirtualLab(LiveLabConfig(...))`` opens a pty speaking the OHC's protocol (``lab.port``),
joins its robots to a ``LiveWorld`` with hidden per-robot truths (``lab.truths``), and films
that world with the virtual camera at ``camera_fps`` lab frames per second, in-process
(``lab.frames()``) and, with ``serve_camera``, as an HTTP MJPEG stream on 127.0.0.1
(``lab.camera_url``). One ``LabClock`` (``lab.clock``, ``time_scale`` times real time) runs
the world, the OHC's timings and the frame timestamps. Robots carry AprilTags numbered by
their uids, as labs label them. The programs' kernels are compiled before the lab is ready
(``warmup.py``), so a first RUN does not freeze it. ``lab.describe()`` is what a lab user
would know.
"""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field, model_validator

from ohc_protocol.clock import MAX_SCALE, LabClock
from sim_backend.errors import LabFailedError
from sim_backend.programs import ProgramRegistry, load_registry
from sim_backend.world.config import TICKS_PER_SECOND, MotionConfig, WorldConfig
from vision_tracker.layout import CORNER_TAG_IDS

from .camera import ArenaScene, CameraFrame, CameraModel, Imaging, RobotPoses, VirtualCamera
from .config import VirtualLabConfig
from .debug_pty import DebugPty, wire
from .labfile import LabFile
from .led_patterns import exposed_levels
from .live import LiveWorld
from .live_camera import LiveCamera
from .ohc import VirtualOHC
from .robot import VirtualRobot
from .stream import FramePublisher, MjpegServer
from .truths import PhysicalTruths, draw_truths, impaired
from .warmup import warm_programs

FIRST_CORNER_TAG = min(CORNER_TAG_IDS)  # robots are tagged below the corner tags' ids


def _physical_world() -> WorldConfig:
    return WorldConfig(motion=MotionConfig(preset="kilobot"))


class LiveLabConfig(VirtualLabConfig):
    """A live virtual lab: the OHC's options plus the world, the clock, placement and the camera.

    ``seed`` seeds everything: the OHC's losses and factory data, the truths, the placement
    (it replaces ``world.seed``) and the robots' noise. ``poses`` (robots, 3: x_mm, y_mm,
    theta_rad) places the robots explicitly, else ``world.formation`` does (random without
    overlap by default). ``truths = False`` gives the plain configured world. ``faults``
    injects faults into robots' motors (their truths, or the plain world's motor profiles):
    ``{uid: 0.0}`` a robot that never moves, ``{uid: 0.5}`` one at half speed.
    """

    model_config = VirtualLabConfig.model_config | {"title": "live virtual lab options"}

    seed: int = Field(0, ge=0, description="seed of everything random in the lab")
    time_scale: float = Field(1.0, gt=0, le=MAX_SCALE, description="lab seconds per wall second")
    world: WorldConfig = Field(default_factory=_physical_world, description="arena, light, ...")
    poses: tuple[tuple[float, float, float], ...] | None = Field(None, description="placement")
    truths: bool = Field(True, description="draw hidden per-robot truths")
    faults: dict[int, float] = Field(
        default_factory=dict,
        description="uid -> share of its straight speed and pivot rates its motors still give "
        "(0: dead motors, 0.5: half speed); hidden like every truth",
    )
    programs: tuple[str, ...] = Field((), description="extra program files or folders")
    emulate: bool = Field(
        False, description="run every robot's flash on an emulated ATmega328P (simavr)"
    )
    camera: bool = Field(True, description="film the world")
    camera_fps: float = Field(10.0, gt=0, le=TICKS_PER_SECOND, description="lab frames per s")
    serve_camera: bool = Field(True, description="serve the frames as MJPEG on 127.0.0.1")
    camera_model: CameraModel = Field(default_factory=CameraModel)
    imaging: Imaging = Field(default_factory=lambda: Imaging(colour=True))

    @model_validator(mode="after")
    def _check_live(self) -> LiveLabConfig:
        if self.poses is not None and len(self.poses) != self.robots:
            raise ValueError(f"poses: {len(self.poses)} given for {self.robots} robots")
        unknown = sorted(set(self.faults) - set(self.uid_list()))
        if unknown:
            raise ValueError(f"faults: no robot has uid(s) {unknown}")
        bad = {uid: share for uid, share in self.faults.items() if not 0 <= share <= 2}
        if bad:
            raise ValueError(f"faults: each share must be 0..2, got {bad}")
        if self.camera and max(self.uid_list()) >= FIRST_CORNER_TAG:
            raise ValueError(
                f"uids: robots are tagged with their uids, which must be below {FIRST_CORNER_TAG}"
                " (higher AprilTag ids mark the arena's corners)"
            )
        return self


class VirtualLab:
    """A running live virtual lab (see the module docstring); ``close()`` ends it."""

    def __init__(
        self, config: LiveLabConfig | None = None, registry: ProgramRegistry | None = None
    ) -> None:
        """``registry`` is the programs' registry if already loaded, else ``config.programs``'s."""
        self.config = config = config or LiveLabConfig()
        self._registry = registry
        self.clock = LabClock(config.time_scale)
        self._closed = False
        self._ohc = VirtualOHC(
            robots=config.robots,
            ir_loss=config.ir_loss,
            seed=config.seed,
            wake_interval_s=config.wake_interval_s,
            page_busy_s=config.page_busy_s,
            ir_repeat_s=config.ir_repeat_s,
            uids=config.uids,
            clock=self.clock,
        )
        self._camera: LiveCamera | None = None
        self._server = None
        self._debug: DebugPty | None = None
        self._listener_uid: int | None = None
        try:
            self._start(config)
        except BaseException:
            self.close()
            raise

    def _start(self, config: LiveLabConfig) -> None:
        uids = config.uid_list()
        faulty = np.array([uids.index(uid) for uid in config.faults], dtype=np.int64)
        shares = np.array(list(config.faults.values()), dtype=float)
        registry = self._registry if self._registry is not None else load_registry(config.programs)
        world = config.world.model_copy(update={"seed": config.seed})
        if not config.emulate:  # emulated robots run their flash, not the registry's kernels
            # Before anyone has the port: a first RUN would compile them with the lab frozen.
            warm_programs(world, registry, truths=config.truths, seed=config.seed)
        with self._ohc.lock:
            swarm = self._ohc.swarm
            self.truths: PhysicalTruths | None = (
                draw_truths(swarm.motor_values, config.seed) if config.truths else None
            )
            if self.truths is not None:
                table = impaired(self.truths.motor_table, faulty, shares)
                self.truths = dataclasses.replace(self.truths, motor_table=table)
            self.live = LiveWorld(
                world,
                uids,
                registry,
                poses=None if config.poses is None else np.array(config.poses, dtype=float),
                truths=self.truths,
                seed=config.seed,
                swarm=swarm,
                emulate=config.emulate,
            )
            if self.truths is None:
                profiles = self.live.world.profiles
                profiles[0] = impaired(profiles[0], faulty, shares)
        self._ohc.attach(self.live)
        arena = config.world.arena
        self.scene = ArenaScene(
            width_mm=arena.width_mm, height_mm=arena.height_mm, obstacles=arena.obstacles
        )
        self.publisher = FramePublisher()
        if config.camera:
            camera = VirtualCamera(
                config.camera_model, scene=self.scene, imaging=config.imaging, seed=config.seed
            )
            # The first frame draws the empty arena once (the slow part); done here, before
            # anyone has the port, it cannot hold up the OHC's thread during an upload.
            camera.render(RobotPoses(*(np.zeros(0),) * 3, np.zeros(0, np.int64)))
            self._camera = LiveCamera(
                camera,
                np.array(uids),
                self._film_snapshot,
                self.clock,
                config.camera_fps,
                self.publisher,
            )
            if config.serve_camera:
                self._server = MjpegServer(self.publisher)

    # ----- lifecycle ---------------------------------------------------------------------
    def __enter__(self) -> VirtualLab:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Stop the camera and the OHC, close the stream server and the pty. Idempotent."""
        if self._closed:
            return
        self._closed = True
        if self._camera is not None:
            self._camera.close()  # closes the publisher: readers and clients end
        if self._server is not None:
            self._server.close()
        if self._debug is not None:
            self._debug.close()
        self._ohc.close()
        live = getattr(self, "live", None)
        if live is not None:
            with self._ohc.lock:
                live.close()

    @property
    def closed(self) -> bool:
        """Whether ``close`` was called."""
        return self._closed

    # ----- what a user connects to -----------------------------------------------------
    @property
    def port(self) -> str:
        """The pty's path: open it as the OHC's serial port."""
        return self._ohc.port

    @property
    def camera_url(self) -> str | None:
        """The MJPEG stream's URL, or None when the frames are not served."""
        return None if self._server is None else self._server.url

    def wire_listener(self, uid: int) -> str:
        """Wire the robot with ``uid`` to a debug-serial pty (as a lab wires one robot to the
        PC); returns the pty's path. A robot wired before is unwired."""
        with self._ohc.lock:
            if self._debug is not None:
                self._debug.close()
            self._debug = wire(self.live, uid)
            self._listener_uid = uid
        return self._debug.path

    @property
    def robots(self) -> list[VirtualRobot]:
        """Read-only views of the robots (kilolib state, flash, EEPROM, ...)."""
        return self._ohc.robots

    @property
    def lock(self) -> threading.RLock:
        """The lock the lab's threads hold while they change the robots or the world."""
        return self._ohc.lock

    def frames(self, timeout_s: float = 5.0) -> Iterator[CameraFrame]:
        """The camera's frames as they come (a slow reader skips to the latest); ends when the
        lab closes or no frame comes for ``timeout_s`` wall seconds."""
        if self._camera is None:
            raise LabFailedError("this virtual lab has no camera (camera = False)")
        cursor = self.publisher.frames()
        while not self._closed:
            frame = cursor.next_frame(timeout_s)
            if frame is None:
                self._check()
                return
            yield frame

    # ----- inspection ----------------------------------------------------------------------
    def _snapshot(self) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """The world advanced to now: its lab time and every robot's pose."""
        with self._ohc.lock:
            self.live.advance_to(self.clock.now())
            return (self.live.t_s, *self.live.poses())

    def _film_snapshot(self) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """What the camera films now: the snapshot and each LED over the exposure ending now."""
        with self._ohc.lock:
            t_s, x, y, theta = self._snapshot()
            led = exposed_levels(self.live.swarm, t_s, self.config.imaging.exposure_time_s)
            return t_s, x, y, theta, led

    def poses(self) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """The lab time now and every robot's true pose (x_mm, y_mm, theta_rad), for tests."""
        return self._snapshot()

    def wait_until(self, predicate: Callable[[VirtualOHC], bool], timeout_s: float) -> bool:
        """Poll ``predicate(ohc)`` under the lock until true or ``timeout_s`` wall seconds pass."""
        self._check()
        return self._ohc.wait_until(predicate, timeout_s)

    def _check(self) -> None:
        camera = self._camera
        if camera is not None and camera.error is not None:
            raise LabFailedError(f"virtual camera stopped: {camera.error!r}") from camera.error

    def status(self) -> dict[str, Any]:
        """The OHC's status plus the lab time (the world advanced to it), programs per robot,
        unknown images and the camera's counters; with ``emulate``, the emulation's speed
        (``emulation``: emulated lab and robot seconds per wall second spent emulating)."""
        self._check()
        status = self._ohc.status()
        with self._ohc.lock:
            now = self.clock.now()
            self.live.advance_to(now)
            uids = [int(u) for u in self.live.swarm.uid]
            names = self.live.program_names()
            unknown = self.live.unknown_images()
            tick = self.live.tick
            emulated = self.live.emulated
            emulation = None if emulated is None else emulated.speed().as_dict()
        counts: dict[str, int] = {}
        for name in names:
            counts[name or "none"] = counts.get(name or "none", 0) + 1
        camera = self._camera
        status |= {
            "time_scale": self.clock.scale,
            "lab_time_s": now,
            "world_tick": tick,
            "programs": counts,
            "program_of": dict(zip(uids, names, strict=True)),
            "unknown_images": [u for u, bad in zip(uids, unknown, strict=True) if bad],
            "camera": {
                "url": self.camera_url,
                "fps": self.config.camera_fps if camera else 0.0,
                "frames_rendered": camera.rendered if camera else 0,
                "frames_dropped": camera.dropped if camera else 0,
            },
        }
        if emulation is not None:
            status["emulation"] = emulation
        return status

    def describe(self) -> dict[str, Any]:
        """The lab file's contents: what a lab user would know (no hidden truths)."""
        return self.lab_file().model_dump(mode="json")

    def lab_file(self) -> LabFile:
        """The lab file as its model (see ``labfile.py``)."""
        scene = self.scene
        corners = scene.corner_tag_positions()
        return LabFile(
            port=self.port,
            camera=self.camera_url,
            time_scale=self.clock.scale,
            camera_height_mm=self.config.camera_model.height_mm,
            arena={
                "width_mm": scene.width_mm,
                "height_mm": scene.height_mm,
                "corner_tags": {
                    "family": scene.family,
                    "size_mm": scene.corner_tag_size_mm,
                    "ids": list(corners),
                    "centres_mm": list(corners.values()),
                },
                "obstacles": list(scene.obstacles),
            },
            roster=[{"tag": uid, "uid": uid} for uid in self.config.uid_list()],
            robot_tag_size_mm=scene.tag_size_mm,
            robot_tag_height_mm=scene.tag_height_mm,
            robot_led_position_mm=scene.led_offset_mm,
            listener=self._listener(),
        )

    def _listener(self) -> dict[str, Any] | None:
        """The wired listener as the lab file records it (None: none wired)."""
        if self._debug is None:
            return None
        return {"uid": self._listener_uid, "debug_port": self._debug.path}

    def write_description(self, path: str | Path) -> Path:
        """Write the lab file (JSON) to ``path``; returns the path."""
        return self.lab_file().write(path)

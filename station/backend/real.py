"""The real backend: an OHC on a serial port and an overhead camera, behind the controller interface.

``RealBackend`` drives hardware: the OHC through ``ohc_protocol.OHCLink`` (any pyserial URL:
a device, a pty) and the camera through a ``vision_tracker`` frame source, the arena
calibration (a file, or made from the first frame with the corner-tag layout and the camera's
height) and the roster, tracked in a background thread. It knows nothing of the virtual lab:
pointed at the virtual lab's pty and camera stream it drives that exactly as it would drive
the hardware. Every wait follows a ``LabClock`` of ``time_scale`` (1 for hardware).

``VirtualBackend`` is the real backend connected to a virtual lab: one described by a lab file
(port, camera URL, time scale, arena layout, roster), or one started in-process for the
purpose and closed with the backend.

What fails while driving the swarm (the port vanishes, the camera dies, the tracking thread
fails) is a ``BackendError`` naming what failed.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ohc_protocol.clock import LabClock
from ohc_protocol.errors import OHCError
from ohc_protocol.link import OHCLink
from ohc_protocol.messages import Message
from ohc_protocol.packets import LedToggle
from ohc_protocol.program import Program
from ohc_protocol.upload import (
    DEFAULT_IR_LOSS,
    UploadConfig,
    passes_needed,
    upload,
    upload_steps,
)
from sim_backend.programs import ProgramRegistry, load_registry
from sim_backend.programs.stand_in import is_stand_in
from station.backend import Backend, BackendError, CameraView, PoseBatch, UploadResult
from station.backend.camera import CameraFeed, arena_from_image
from station.backend.upload_watch import FRAME_LAG_WALL_S, BootWatch
from vision_tracker.arena import ArenaCalibration, ArenaLayout
from vision_tracker.errors import ArenaCalibrationError, TrackerError
from vision_tracker.frames import Frame
from vision_tracker.layout import TAG_FAMILY
from vision_tracker.pipeline import TrackingPipeline
from vision_tracker.roster import Roster, RosterEntry
from vision_tracker.sources import open_source
from vision_tracker.tag_detector import DetectorConfig
from vision_tracker.tracker import TrackerConfig

FIRST_FRAME_TIMEOUT_S = 30.0  # wall seconds to wait for the camera's first frame
FRAME_TIMEOUT_S = 5.0  # wall seconds without a frame before the camera counts as dead
LATE_FRAME_S = 2.0  # wall seconds an observation waits past its end for late frames
POLL_S = 0.1
MAX_MEASURED_LOSS = 0.5  # a measured part loss above this bounds the passes as this would


class RealBackend(Backend):
    """An OHC on ``port`` (a device, a pty, any pyserial URL; None: the one FTDI OHC attached)
    and a ``camera`` (device index, URL, video file, or any frame source) with the ``roster``
    (a Roster or a roster file) and the arena ``calibration`` (one, a file, or None: made from
    the first frame with ``layout``, ``camera_height_mm`` and ``tag_height_mm``).
    ``family`` and ``detector`` (aruco, apriltag3 or auto) say how tags are found.
    ``time_scale``: lab seconds per wall second (1 for hardware). ``registry``: the programs
    the station knows (default: the built-in ones and $KILOSTATION_PROGRAMS'); an upload of
    an image none of them has is warned about. ``ir_loss``: the IR part loss an upload
    assumes when it bounds its passes (5%). ``real_robots`` (True): the robots are real,
    so a stand-in image (it halts them) is refused; the virtual backend sets it False.
    """

    name = "real"

    def __init__(
        self,
        port: str | None = None,
        camera: Any = None,
        *,
        calibration: ArenaCalibration | str | Path | None = None,
        roster: Roster | str | Path | None = None,
        time_scale: float = 1.0,
        layout: ArenaLayout | None = None,
        camera_height_mm: float | None = None,
        tag_height_mm: float = 0.0,
        family: str = TAG_FAMILY,
        detector: str = "auto",
        registry: ProgramRegistry | None = None,
        tracker: TrackerConfig | None = None,
        upload_config: UploadConfig | None = None,
        ir_loss: float = DEFAULT_IR_LOSS,
        first_frame_timeout_s: float = FIRST_FRAME_TIMEOUT_S,
        real_robots: bool = True,
        notify: Callable[[str], None] | None = None,
        _on_close: Callable[[], None] | None = None,
    ) -> None:
        try:
            clock = LabClock(time_scale)
        except ValueError as error:
            raise BackendError(f"real backend: {error}") from None
        if not 0.0 <= ir_loss < 1.0:
            raise BackendError(f"real backend: ir_loss must be in [0, 1), got {ir_loss:g}")
        if camera is None:
            raise BackendError("real backend: no camera given (a device index, URL or file)")
        super().__init__(clock=clock, notify=notify)
        self._closed = True  # until everything is open: a failed open is not a leak
        self._on_close = _on_close
        self.real_robots = real_robots
        self._link: OHCLink | None = None
        self._feed: CameraFeed | None = None
        self._registry = registry if registry is not None else load_registry()
        self._upload_config = upload_config or default_upload_config(self.clock.scale)
        self.ir_loss = float(ir_loss)
        try:
            self._pipelines = _Pipelines(
                roster if isinstance(roster, Roster) else _load_roster(roster),
                _load_calibration(calibration),
                layout or ArenaLayout(),
                camera_height_mm,
                float(tag_height_mm),
                _detector_config(family, detector),
                tracker,
                self._notify,
            )
            self._link = _open_link(port, clock)
            self.port = self._link.port
            self._feed = self._open_camera(camera, first_frame_timeout_s)
        except BaseException:
            self._release()
            raise
        self._closed = False

    # ----- opening -----------------------------------------------------------------------
    def _open_camera(self, camera: Any, timeout_s: float) -> CameraFeed:
        """Start tracking the camera's frames; wait for the first one (it may calibrate)."""
        try:
            source = open_source(camera)
        except TrackerError as error:
            raise BackendError(f"real backend: {error}") from None
        self.camera = getattr(source, "description", str(camera))
        feed = CameraFeed(
            iter(source),
            self._pipelines.make,
            self.clock,
            description=self.camera,
            on_close=source.close,
            notify=self._notify,  # not a bound method: the feed keeps no backend alive
        )
        if not feed.wait_started(timeout_s):
            failure = feed.failure.message if feed.failure else f"no frame in {timeout_s:g} s"
            feed.close()
            raise BackendError(f"real backend: {failure}")
        return feed

    @property
    def calibration(self) -> ArenaCalibration | None:
        """The arena calibration in use (given, or made from the first frame)."""
        return self._pipelines.calibration

    @property
    def roster(self) -> Roster:
        """Which tag is on which robot."""
        return self._pipelines.roster

    # ----- what the base class asks for ----------------------------------------------------
    def _check_program(self, program: Program) -> None:
        if self.real_robots and is_stand_in(program.image):
            raise BackendError(
                f"program {program.name!r} has only a stand-in image, which halts real robots: "
                "build its real image first with `kilostation programs build --kilolib PATH` "
                "(the virtual backend runs stand-ins)"
            )

    def _upload(
        self, program: Program, *, passes, duration_s, max_passes, progress, cancel
    ) -> UploadResult:
        bundle = self._registry.by_hash(program.sha256)
        if bundle is None:
            self.notify(
                f"program {program.name!r}: its image ({program.sha256[:12]}...) is not a "
                "registered program, so no simulator controller matches it"
            )
        config = self._config_for(program, passes, duration_s, max_passes)
        watch = BootWatch(
            self._feed, self._uids(), self.clock.now, FRAME_LAG_WALL_S * self.clock.scale
        )
        verifying = not self._explicit(passes, duration_s)
        measuring = verifying and max_passes is None
        steps = {"boot": config.bootload_s > 0, "packets": 0}
        judged = {"start": None, "bound": config.passes}
        pages_from = 1  # the first pass's packet 0 is the size packet, then the pages

        def seen(count: int) -> None:
            """Read the LEDs as packets go; in the first pass, a frame after every page."""
            if steps["boot"]:
                steps["boot"] = False
            else:
                steps["packets"] += count
                packet = steps["packets"] - 1
                if pages_from <= packet <= program.page_count:
                    watch.page_shown(self.clock.now(), first=packet == pages_from)
                else:
                    watch.take()
            if progress is not None:
                progress(count)

        def after_pass(done: int) -> bool:
            """Whether every tracked robot was seen out of its bootloader after this pass
            (or out of reach of any); after the first, the bound the measured loss sets."""
            if not verifying:
                watch.take()
                return False
            judged["end"] = self.clock.now()
            judged["start"] = watch.settle(judged["end"], full=False)
            if (
                done == 1
                and measuring
                and (measured := watch.measured_loss(self.ir_loss)) is not None
            ):
                judged["bound"] = passes_needed(
                    program.page_count,
                    min(measured[0], MAX_MEASURED_LOSS),
                    robots=max(len(watch.tracked), 1),
                )
                self.notify(
                    f"part loss measured from {measured[1]} page flashes: {measured[0]:.1%}; "
                    f"passing at most {judged['bound']} times"
                )
            return watch.all_left(judged["start"])

        with self._linked("uploading"):
            report = upload(
                self._link,
                program,
                config,
                progress=seen,
                cancel=cancel,
                after_pass=after_pass,
                pass_bound=lambda: judged["bound"],
            )
        if report.ended_by != "programmed" or judged["start"] is None:
            judged["start"] = watch.settle(judged.get("end", self.clock.now()), full=True)
        verdicts = watch.verdicts(judged["start"])
        measured = watch.measured_loss(self.ir_loss)
        return UploadResult(
            program=report.program,
            page_count=report.page_count,
            passes_completed=report.passes_completed,
            elapsed_s=report.elapsed_s,
            ended_by=report.ended_by,
            controller=None if bundle is None else f"{bundle.name} ({bundle.controller})",
            programmed={uid: v.programmed for uid, v in verdicts.items()},
            verified=any(v.programmed is not None for v in verdicts.values()),
            why={uid: v.why for uid, v in verdicts.items()},
            measured_ir_loss=None if measured is None else measured[0],
            loss_pages=0 if measured is None else measured[1],
            max_passes=judged["bound"],
        )

    def _explicit(self, passes: int | None, duration_s: float | None) -> bool:
        """Whether the passes or a time limit were asked for (then exactly those are sent)."""
        fixed = {"passes", "duration_s"} & self._upload_config.model_fields_set
        return passes is not None or duration_s is not None or bool(fixed)

    def _config_for(
        self, program: Program, passes: int | None, duration_s: float | None, max_passes=None
    ) -> UploadConfig:
        """The upload settings: the passes or time limit asked for, or else at most
        ``max_passes`` (default: what ``ir_loss`` needs for every tracked robot)."""
        if not self._explicit(passes, duration_s):
            bound = max_passes or passes_needed(
                program.page_count, self.ir_loss, robots=max(len(self._uids()), 1)
            )
            return self._upload_config.model_copy(update={"passes": bound})
        if passes is None and duration_s is None:
            return self._upload_config
        return self._upload_config.model_copy(update={"passes": passes, "duration_s": duration_s})

    def _upload_steps(self, program: Program, passes, duration_s) -> int | None:
        return upload_steps(program, self._config_for(program, passes, duration_s))

    def _broadcast(self, message: Message, duration_s: float, keep: bool) -> None:
        with self._linked("broadcasting"):
            self._link.broadcast(message, duration_s, keep=keep)

    def _send_once(self, message: Message) -> None:
        with self._linked("sending"):
            self._link.send_once(message)

    def _stop_broadcast(self) -> None:
        with self._linked("stopping the broadcast"):
            self._link.stop()

    def _toggle_led(self) -> None:
        with self._linked("toggling the OHC's LED"):
            self._link.send(LedToggle(), paced=False)

    def _camera_view(self) -> CameraView | None:
        tracked, calibration = self._feed.latest, self._pipelines.calibration
        if tracked is None or calibration is None:
            return None
        return CameraView(tracked.frame.image, tracked.frame.t_s, tracked.poses, calibration)

    def _observe(self, duration_s: float | None, every_s: float | None) -> Iterator[PoseBatch]:
        feed, clock = self._feed, self.clock
        start = clock.now()
        end = float("inf") if duration_s is None else start + duration_s
        late_s = LATE_FRAME_S * clock.scale
        last_yield = -float("inf")
        last_frame_wall = time.monotonic()
        while True:
            self._check_open()
            if feed.failure is not None:
                raise BackendError(f"{feed.failure.message}; observation stopped")
            batch = feed.next_batch(POLL_S)
            if batch is None:
                if clock.now() > end + late_s:
                    return
                silent = time.monotonic() - last_frame_wall
                if silent > FRAME_TIMEOUT_S and feed.failure is None:
                    raise BackendError(f"{self.camera}: no frame for {silent:.1f} s")
                continue
            last_frame_wall = time.monotonic()
            if batch.t_s < start or batch.t_s <= last_yield:
                continue  # from before this observation, or a frame of the same instant
            if batch.t_s > end:
                return
            if every_s is not None and batch.t_s - last_yield < 0.75 * every_s:
                continue
            last_yield = batch.t_s
            yield batch

    def _uids(self) -> tuple[int, ...]:
        return tuple(int(u) for u in self._pipelines.roster.uids)

    def _close(self) -> None:
        self._release()

    def _release(self) -> None:
        """Close the link (STOP if it left a broadcast), the camera, and whatever asked to be told."""
        try:
            if self._feed is not None:
                self._feed.close()
            if self._link is not None:
                try:
                    self._link.close()
                except OHCError as error:
                    self.notify(f"closing the OHC link: {error}")
        finally:
            if self._on_close is not None:
                on_close, self._on_close = self._on_close, None
                on_close()

    def _linked(self, doing: str):
        """A context turning a lost port into a BackendError naming the port."""
        return _link_errors(self.port, doing)


@dataclass
class _Pipelines:
    """Makes the tracking pipeline at the first frame, calibrating the arena from it when no
    calibration was given. (Holds no reference to the backend, so a backend never closed is
    still collected and warned about.)"""

    roster: Roster
    calibration: ArenaCalibration | None
    layout: ArenaLayout
    camera_height_mm: float | None
    tag_height_mm: float
    detector: DetectorConfig
    tracker: TrackerConfig | None
    notify: Callable[[str], None]

    def make(self, first: Frame) -> TrackingPipeline:
        if self.calibration is None:
            calibration = arena_from_image(
                first.image,
                layout=self.layout,
                camera_height_mm=self.camera_height_mm,
                tag_height_mm=self.tag_height_mm,
                detector=self.detector,
            )
            self.notify(
                f"arena calibrated from the camera's first frame (corner tags "
                f"{list(calibration.corner_tags_used)}, error {calibration.reprojection_error_mm:.2f} mm)"
            )
            self.calibration = calibration
        return TrackingPipeline(self.calibration, self.roster, self.detector, self.tracker)


def _detector_config(family: str, detector: str) -> DetectorConfig:
    """How the backend finds tags; a family or detector it cannot use is a BackendError."""
    import pydantic

    from ohc_protocol.files import describe_problems

    try:
        return DetectorConfig(family=family, detector=detector)
    except pydantic.ValidationError as error:
        raise BackendError(f"real backend: {describe_problems(error)}") from None


@contextlib.contextmanager
def _link_errors(port: str, doing: str) -> Iterator[None]:
    """Turn an OHCError while ``doing`` something into a BackendError naming the port."""
    try:
        yield
    except OHCError as error:
        raise BackendError(f"OHC port {port}, {doing}: {error}") from error


def _open_link(port: str | None, clock: LabClock) -> OHCLink:
    try:
        return OHCLink(port, clock=clock)
    except OHCError as error:
        raise BackendError(f"real backend: {error}") from None


def _load_roster(roster: str | Path | None) -> Roster:
    if roster is None:
        raise BackendError("real backend: no roster given (which tag is on which robot)")
    return Roster.load(roster)


def _load_calibration(calibration: ArenaCalibration | str | Path | None) -> ArenaCalibration | None:
    if calibration is None or isinstance(calibration, ArenaCalibration):
        return calibration
    try:
        return ArenaCalibration.load(calibration)
    except ArenaCalibrationError as error:
        raise BackendError(f"real backend: {error}") from None


# ----- the virtual lab as a real one -------------------------------------------------------------


class VirtualBackend(RealBackend):
    """The real backend connected to a virtual lab: the lab described by the file ``lab``, or
    (``lab=None``) a lab started for the purpose with ``lab_options`` (those of
    ``sim_backend.virtual_lab.lab.LiveLabConfig``) and closed with the backend (``lab`` may
    also be a lab file already read, a ``LabFile``). ``options``
    go to RealBackend (calibration, registry, tracker, notify, ...)."""

    name = "virtual"

    def __init__(
        self,
        lab: Any = None,
        *,
        lab_options: dict[str, Any] | None = None,
        **options: Any,
    ) -> None:
        self.lab = None
        if lab is not None and lab_options:
            raise BackendError("virtual backend: give a lab file or lab options, not both")
        if lab is None:
            self.lab = _start_lab(lab_options or {})
            description = self.lab.lab_file()
        else:
            description = _read_lab_file(lab)
        if description.camera is None:
            self._close_lab()
            raise BackendError("virtual backend: the lab serves no camera stream to observe")
        try:
            super().__init__(
                **{**lab_connection(description), "real_robots": False, **options},
                _on_close=self._close_lab,
            )
        except BaseException:
            self._close_lab()
            raise

    def _close_lab(self) -> None:
        if self.lab is not None:
            self.lab.close()


def lab_connection(description) -> dict[str, Any]:
    """RealBackend's options from a lab file's content: port, camera, clock, layout, roster."""
    corners = description.arena.corner_tags
    return {
        "port": description.port,
        "camera": description.camera,
        "time_scale": description.time_scale,
        "roster": Roster(
            [RosterEntry(tag=line.tag, uid=line.uid) for line in description.roster],
            source="the lab file's roster",
        ),
        "layout": ArenaLayout(
            corner_tags=dict(zip(corners.ids, corners.centres_mm, strict=True)),
            corner_tag_size_mm=corners.size_mm,
        ),
        "camera_height_mm": description.camera_height_mm,
        "tag_height_mm": description.robot_tag_height_mm,
        "family": corners.family,
    }


def _read_lab_file(lab):
    """A lab file's content: read from its path, or already read."""
    from sim_backend.virtual_lab.labfile import LabFile, load_lab_file

    return lab if isinstance(lab, LabFile) else load_lab_file(lab)


def _start_lab(options: dict[str, Any]):
    from sim_backend.virtual_lab.lab import LiveLabConfig, VirtualLab

    return VirtualLab(LiveLabConfig(**options))


def default_upload_config(time_scale: float) -> UploadConfig:
    """kilogui's 130 ms pacing on hardware; 300 ms (another OHC tool's pacing) when driving a
    time-scaled lab, where 130 ms of lab time is a few wall milliseconds a busy machine can miss."""
    return UploadConfig() if time_scale <= 1 else UploadConfig(packet_gap_s=0.3)

"""Watching an upload through the camera: which tracked robots left their bootloader, and why.

A robot in its bootloader shows blue: RGB(0,0,3) for 5 ms every second while it waits for a
page, a steady dim blue RGB(0,0,1) once parts arrive, and a steady green RGB(0,3,0) after it
writes a page. One that wrote every page runs the new program, IDLE: a 1 ms green flash every
200 ms, which a frame shows faintly or not at all, so its LED reads (nearly) dark.

A single frame cannot tell much (the waiting blink fills a sixth of a 30 ms exposure once a
second), so ``BootWatch`` judges each robot from the LED levels integrated over the frames of
a lab-time window sized from the camera's measured frame rate:

- still in the bootloader: blue or a page's green seen in the window (positive evidence);
- programmed: seen taking pages during the upload (a page's green, or blue in two frames in
  a row), then only the program's LED (dark, or IDLE's faint green) in enough frames of the
  window;
- not programmed: read through the whole upload and never seen in the bootloader (it did not
  hear BOOT), or seen only blinking (it heard BOOT but no page);
- unknown otherwise (not tracked, too few frames), never reported as programmed.

The first pass also measures the IR part loss: after each page every robot taking pages shows
whether it wrote it (green: all 22 parts came) or not (dim blue).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ohc_protocol.upload import PARTS_PER_PAGE
from station.backend.camera import CameraFeed
from station.backend.interface import Observation

BLUE_SEEN = 0.3  # blue level that shows the bootloader (its blink reads ~0.5, dim blue ~1)
PAGE_GREEN = 1.5  # green level of a page just written (IDLE's 1 ms flash reads far below)
PAGE_SHOWN_S = (
    0.2  # lab s after a page packet when the robots show it (34 ms on the wire, 117 ms of parts)
)
FRAME_LAG_WALL_S = 0.05  # wall s a frame may take to reach the station (encoding, transport)
SETTLE_S = 0.3  # lab s after a pass before the LEDs tell (the OHC's last parts are on air)
WINDOW_FRAMES = 3  # readings of a robot out of its bootloader that judge it programmed
MIN_WINDOW_S = 1.0  # lab s a window lasts at least
WINDOW_MARGIN = 2.0  # the window holds this many times WINDOW_FRAMES frames' time
SILENT_WALL_S = 10.0  # wall s without a frame: the camera counts as silent, waiting ends
PRIOR_PAGES = 4  # robot-pages the prior part loss counts for in the measured one
RATE_FRAMES = 30  # the frame rate is measured over the last this-many frames


@dataclass(frozen=True)
class Verdict:
    """One robot's judgement and why: ``kind`` is "left" (programmed), "booting" (still in
    its bootloader), "waiting" (heard BOOT, no page), "unreached" (never in its bootloader)
    or "unknown"."""

    kind: str
    why: str

    @property
    def programmed(self) -> bool | None:
        """True when it left its bootloader, None when unknown, else False."""
        return {"left": True, "unknown": None}.get(self.kind, False)


DARK, BLUE, GREEN = 0, 1, 2  # what one frame shows of a robot's LED


@dataclass
class _Robot:
    """What the camera showed of one robot during the upload."""

    readings: list[tuple[float, int]] = field(default_factory=list)  # (lab s, DARK/BLUE/GREEN)
    blue_frames: int = 0
    pages: bool = False  # seen taking pages (see ``add``)

    def add(self, t_s: float, kind: int) -> None:
        """One frame's reading. A page's green, or blue in two frames in a row, shows the
        robot taking pages: the waiting blink (5 ms once a second) is rarely in two frames
        in a row, and a camera whose rate locks onto it sees it in every frame."""
        self.blue_frames += kind == BLUE
        before = self.readings[-1][1] if self.readings else DARK
        self.pages |= kind == GREEN or (kind == BLUE and before == BLUE)
        self.readings.append((t_s, kind))


@dataclass
class BootWatch:
    """The LEDs of the tracked robots ``uids`` during one upload (read from ``feed``);
    ``now()`` is the lab clock, ``lag_s`` the lab s a frame may take to arrive (the station
    stamps frames on arrival, so a frame stamped ``lag_s`` after a page may not show it)."""

    feed: CameraFeed
    uids: tuple[int, ...]
    now: Callable[[], float]
    lag_s: float = 0.0
    tracked: set[int] = field(default_factory=set)
    _robots: dict[int, _Robot] = field(default_factory=dict)
    _times: list[float] = field(default_factory=list)
    _latest_t: float = -float("inf")
    _page_whole: int = 0
    _page_seen: int = 0
    _silent: bool = False

    # ----- reading the camera ------------------------------------------------------------
    def take(self, timeout_s: float = 0.0) -> bool:
        """Read the batches the camera has tracked (waiting up to ``timeout_s`` wall s for
        one); True if any came."""
        got = False
        while (batch := self.feed.next_batch(timeout_s if not got else 0.0)) is not None:
            got = True
            self._add(batch)
        return got

    def _add(self, batch) -> None:
        if batch.t_s <= self._latest_t:
            return
        self._latest_t = batch.t_s
        self._times = [*self._times[-RATE_FRAMES + 1 :], batch.t_s]
        self.tracked.update(int(u) for u in batch.uid)
        if not isinstance(batch, Observation) or batch.led_levels is None:
            return
        levels = np.asarray(batch.led_levels, np.float64)
        read = np.isfinite(levels).all(axis=1)
        kinds = np.where(
            np.nan_to_num(levels[:, 1]) >= PAGE_GREEN,
            GREEN,
            np.where(np.nan_to_num(levels[:, 2]) >= BLUE_SEEN, BLUE, DARK),
        )
        for uid, ok, kind in zip(batch.uid.tolist(), read, kinds.tolist(), strict=True):
            if ok:
                self._robots.setdefault(int(uid), _Robot()).add(batch.t_s, kind)

    @property
    def frame_rate(self) -> float | None:
        """Frames per lab second the camera delivers, measured over the last frames."""
        times = self._times
        if len(times) < 2 or times[-1] <= times[0]:
            return None
        return (len(times) - 1) / (times[-1] - times[0])

    def window_s(self) -> float:
        """Lab s a judging window lasts: twice WINDOW_FRAMES frames at the measured rate."""
        rate = self.frame_rate
        if rate is None:
            return 4 * MIN_WINDOW_S
        return max(MIN_WINDOW_S, WINDOW_MARGIN * WINDOW_FRAMES / rate)

    def _wait_frames(self, done: Callable[[], bool], until_s: Callable[[], float]) -> None:
        """Read batches until ``done()``, the frames reach lab time ``until_s()``, the camera
        fails or is silent for SILENT_WALL_S."""
        silent_since = time.monotonic()
        while not done() and self.feed.failure is None:
            if self._latest_t >= until_s():
                return
            if self.take(0.05):
                silent_since = time.monotonic()
                self._silent = False
            elif self._silent or time.monotonic() - silent_since > SILENT_WALL_S:
                self._silent = True  # later waits give up at once until a frame comes
                return

    # ----- the first pass: one frame after every page ---------------------------------------
    def page_shown(self, t_s: float, *, first: bool = False) -> None:
        """After a page packet sent at ``t_s`` (lab s): a frame showing it, and what it says
        of the part loss (a robot taking pages shows green when it wrote the page, blue when
        a part was lost, and goes dark when it was its last). After the ``first`` page the
        frames' lag is measured: the first frame that shows a robot lit (they were dark)."""
        if first:
            self._measure_lag(t_s)
        shown = t_s + PAGE_SHOWN_S + self.lag_s
        self._wait_frames(lambda: self._latest_t >= shown, lambda: shown + self.window_s())
        for robot in self._robots.values():
            if not robot.readings or robot.readings[-1][0] < shown:
                continue
            kind = robot.readings[-1][1]
            if kind in (BLUE, GREEN) or (kind == DARK and robot.pages):
                self._page_seen += 1
                self._page_whole += kind != BLUE

    def _measure_lag(self, t_s: float) -> None:
        """Wait for the first frame after ``t_s`` that shows a robot lit (a page's parts on
        it); the frames' lag is how much later than PAGE_SHOWN_S it came (kept if none)."""
        shown = t_s + PAGE_SHOWN_S

        def lit() -> bool:
            return any(
                r.readings and r.readings[-1][0] >= shown and r.readings[-1][1] != DARK
                for r in self._robots.values()
            )

        self._wait_frames(lit, lambda: shown + self.lag_s + self.window_s())
        if lit():
            self.lag_s = max(0.0, self._latest_t - shown)

    def measured_loss(self, prior: float) -> tuple[float, int] | None:
        """The IR part loss the page flashes show, and from how many robot-pages; None
        before any. A page is whole when its 22 parts all come, (1 - loss)^22; the share
        seen whole is weighed with PRIOR_PAGES robot-pages at the ``prior`` loss."""
        if self._page_seen == 0:
            return None
        prior_whole = (1.0 - prior) ** PARTS_PER_PAGE
        whole = (self._page_whole + PRIOR_PAGES * prior_whole) / (self._page_seen + PRIOR_PAGES)
        return float(1.0 - whole ** (1.0 / PARTS_PER_PAGE)), self._page_seen

    # ----- judging after a pass --------------------------------------------------------
    def settle(self, pass_end_s: float, *, full: bool) -> float:
        """Watch after a pass that ended at ``pass_end_s`` (lab s) until every tracked robot
        is judged, or (unless ``full``) one is seen still in its bootloader (another pass is
        due anyway), or the window (lab s, from the frame rate) ends; returns its start
        (SETTLE_S and the frames' lag after the pass)."""
        start = pass_end_s + SETTLE_S + self.lag_s

        def done() -> bool:
            kinds = [v.kind for u, v in self._verdicts(start).items() if u in self.tracked]
            if not full and "booting" in kinds:
                return True
            return bool(kinds) and "unknown" not in kinds

        self._wait_frames(done, lambda: start + self.window_s())
        return start

    def all_left(self, start: float) -> bool:
        """Whether no more passes can help: every tracked robot left its bootloader or was
        never reached (judged in the window from ``start``)."""
        kinds = {v.kind for u, v in self._verdicts(start).items() if u in self.tracked}
        return bool(kinds) and kinds <= {"left", "unreached"}

    def verdicts(self, start: float) -> dict[int, Verdict]:
        """Per robot of ``uids``: the judgement of the window from ``start`` and why."""
        return self._verdicts(start)

    def _verdicts(self, start: float) -> dict[int, Verdict]:
        return {uid: self._judge(uid, start) for uid in self.uids}

    def _judge(self, uid: int, start: float) -> Verdict:
        robot = self._robots.get(uid)
        if uid not in self.tracked:
            return Verdict("unknown", "not seen by the camera")
        if robot is None:
            return Verdict("unknown", "its LED could not be read")
        window = [kind for t, kind in robot.readings if t >= start]
        lit = sum(kind != DARK for kind in window)
        if lit:
            return Verdict(
                "booting",
                f"still in its bootloader (blue or green in {lit} of {len(window)} frames "
                "after the pass)",
            )
        if len(window) < WINDOW_FRAMES:
            return Verdict("unknown", f"only {len(window)} frames of its LED after the pass")
        if robot.pages:
            return Verdict(
                "left",
                f"seen taking pages, then the program's LED in {len(window)} frames",
            )
        if robot.blue_frames:
            return Verdict("waiting", "heard BOOT (its bootloader's blink seen) but no page")
        return Verdict(
            "unreached",
            f"never seen in its bootloader in {len(robot.readings)} frames: it did not hear "
            "BOOT (out of the OHC's reach?)",
        )

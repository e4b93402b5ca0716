"""Uploading a program: BOOT, then passes of the size packet and every page, then STOP.

A time limit counts the pages, not the BOOT phase before them, and must fit one pass.

The OHC never acknowledges, so the host repeats whole passes: a robot that missed part of a
page gets it on a later pass. Packets are paced at least ``packet_gap_s`` apart (>= 130 ms
on the hardware: the OHC loses serial bytes while it sends a page with interrupts off).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable
from dataclasses import dataclass

from pydantic import Field, model_validator

from ohc_protocol.errors import LinkLostError, UploadInterruptedError, UploadTimeError
from ohc_protocol.link import OHCLink
from ohc_protocol.messages import Message, MessageType
from ohc_protocol.pacing import Cancel
from ohc_protocol.packets import ForwardMsg
from ohc_protocol.program import Program
from ohc_protocol.strict import StrictModel

HARDWARE_MIN_GAP_S = 0.130
DEFAULT_PASSES = 3
PARTS_PER_PAGE = 22  # IR messages of 6 bytes that make one 128-byte page
DEFAULT_IR_LOSS = 0.05  # the part loss assumed when none is given or measured
TARGET_SHARE = 0.99
MAX_NEEDED_PASSES = 10_000


class UploadConfig(StrictModel):
    """How long and how fast to upload (seconds). Give ``passes``, ``duration_s`` or both."""

    packet_gap_s: float = Field(HARDWARE_MIN_GAP_S, ge=0.0, le=10.0)
    passes: int | None = Field(None, ge=1)
    duration_s: float | None = Field(None, gt=0.0)
    bootload_s: float = Field(3.0, ge=0.0)

    @model_validator(mode="after")
    def _default_passes(self) -> UploadConfig:
        if self.passes is None and self.duration_s is None:
            object.__setattr__(self, "passes", DEFAULT_PASSES)
        return self

    @property
    def below_hardware_pacing(self) -> bool:
        """True if packets would come faster than a real OHC can take boot pages."""
        return self.packet_gap_s < HARDWARE_MIN_GAP_S


@dataclass(frozen=True)
class UploadReport:
    """What an upload did: passes completed, packets sent, time taken (lab s), why it ended."""

    program: str
    page_count: int
    passes_completed: int
    packets_sent: int
    elapsed_s: float
    ended_by: str  # "passes", "time", "cancel" or "programmed" (after_pass said so)

    @property
    def packets_per_pass(self) -> int:
        return self.page_count + 1


def passes_needed(
    page_count: int, loss: float, *, robots: int = 1, target: float = TARGET_SHARE
) -> int:
    """The fewest passes after which every robot of ``robots`` has every page with
    probability ``target``, when each IR part is lost with probability ``loss``.

    A page is written in a pass only when all its 22 parts arrive: (1 - loss)^22. A robot
    needs each of its ``page_count`` pages in some pass, so P(robot done in n passes) =
    (1 - (1 - (1 - loss)^22)^n)^page_count, and the robots are independent: n is the least
    with P^robots >= target (robots=1: ``target`` of robots programmed, on average).
    """
    if page_count < 1 or robots < 1 or not 0.0 < target < 1.0:
        raise ValueError("passes_needed: page_count and robots >= 1, 0 < target < 1")
    if not 0.0 <= loss < 1.0:
        raise ValueError(f"passes_needed: part loss must be in [0, 1), got {loss:g}")
    whole = (1.0 - loss) ** PARTS_PER_PAGE
    if whole >= 1.0:
        return 1
    # per page: 1 - (1 - whole)^n >= target^(1 / (page_count * robots))
    per_page = target ** (1.0 / (page_count * robots))
    n = math.ceil(math.log(1.0 - per_page) / math.log(1.0 - whole) - 1e-9)
    return min(max(n, 1), MAX_NEEDED_PASSES)


def pass_floor_s(page_count: int, packet_gap_s: float = HARDWARE_MIN_GAP_S) -> float:
    """The least time one pass takes at the given pacing: (pages + size packet) x gap."""
    return (page_count + 1) * packet_gap_s


def check_time_fits(
    program: Program,
    config: UploadConfig,
    *,
    time_name: str = "duration_s",
    gap_name: str = "packet_gap_s",
) -> None:
    """Refuse a time limit that cannot fit one pass of ``program`` at the configured pacing.

    The limit counts the pages, not the BOOT phase before them. ``time_name`` and
    ``gap_name`` are what the error calls the two settings (a CLI passes its option names).
    """
    if config.duration_s is None:
        return
    floor = pass_floor_s(program.page_count, config.packet_gap_s)
    if config.duration_s < floor:
        raise UploadTimeError(
            f"{time_name} {config.duration_s:g} s cannot fit one pass of {program.name}: its "
            f"{program.page_count + 1} packets take at least {floor:.2f} s at "
            f"{config.packet_gap_s * 1000:g} ms apart ({gap_name}); give at least {floor:.2f} s"
        )


def upload_steps(program: Program, config: UploadConfig) -> int | None:
    """The steps ``upload`` reports to ``progress`` when it runs to its end: the BOOT phase
    (one step, when sent), then every packet; None when a time limit leaves it unknown."""
    boot = 1 if config.bootload_s > 0 else 0
    per_pass = program.page_count + 1
    totals = [per_pass * config.passes] if config.passes is not None else []
    if config.duration_s is not None and config.packet_gap_s > 0:
        totals.append(int(config.duration_s / config.packet_gap_s) + 1)
    return boot + min(totals) if totals else None


def upload(
    link: OHCLink,
    program: Program,
    config: UploadConfig | None = None,
    *,
    progress: Callable[[int], None] | None = None,
    cancel: Cancel | None = None,
    after_pass: Callable[[int], bool] | None = None,
    pass_bound: Callable[[], int | None] | None = None,
) -> UploadReport:
    """Program the robots in range; STOP at the end.

    BOOT is sent and held for ``config.bootload_s``; then passes of the size packet and every
    page follow until ``config.passes`` passes or ``config.duration_s`` seconds of pages
    (whichever first), or until ``cancel()`` turns true. ``progress(n)`` is told each step:
    the BOOT phase as one step when it ends, then each packet. A time limit that cannot fit
    one pass is refused (UploadTimeError) before anything is sent. STOP is sent on every way
    out, Ctrl-C included, at least 130 ms after the last packet. ``after_pass(n)`` is asked
    after each complete pass n: True ends the upload there (``ended_by`` "programmed": the
    caller saw every robot leave its bootloader). ``pass_bound()``, when given, is asked
    before each pass for the passes to send at most (a bound the caller measures as the
    upload goes, e.g. from the part loss it saw; None: ``config.passes``). If the port fails,
    UploadInterruptedError says how far it got and what the robots are left doing.
    """
    config = config or UploadConfig()
    check_time_fits(program, config)
    previous_gap_s = link.packet_gap_s
    link.packet_gap_s = config.packet_gap_s
    packets = program.pass_packets()
    clock = link.clock
    started = clock.now()
    passes_done = 0
    ended_by: str | None = None
    first_packet = link.packets_sent
    try:
        if config.bootload_s > 0:
            link.send(ForwardMsg(Message.command(MessageType.BOOT)))
            first_packet = link.packets_sent
            if not clock.wait(config.bootload_s, cancel):
                ended_by = "cancel"
            elif progress is not None:
                progress(1)
        # The time limit covers the pages: it starts once BOOT has been held.
        deadline = clock.now() + config.duration_s if config.duration_s is not None else None

        def bound() -> int | None:
            asked = pass_bound() if pass_bound is not None else None
            return config.passes if asked is None else asked

        while ended_by is None and ((limit := bound()) is None or passes_done < limit):
            ended_by = _send_pass(link, packets, deadline, cancel, progress)
            passes_done += ended_by is None
            if ended_by is None and after_pass is not None and after_pass(passes_done):
                ended_by = "programmed"
        sent = link.packets_sent - first_packet
    except LinkLostError as error:
        sent = link.packets_sent - first_packet
        raise UploadInterruptedError(
            f"{error}; upload of {program.name} stopped after {passes_done} complete passes "
            f"({sent} packets): robots that did not write every page are still in their "
            "bootloader (blinking blue), the others run the new program (IDLE)",
            passes_completed=passes_done,
            packets_sent=sent,
        ) from None
    finally:
        # STOP keeps at least the hardware gap even when pages were sent faster: a STOP
        # that lands while the OHC sends a page is lost and would leave it broadcasting.
        link.packet_gap_s = max(config.packet_gap_s, HARDWARE_MIN_GAP_S)
        if not link.closed:
            with contextlib.suppress(LinkLostError):
                link.stop_or_explain()
        link.packet_gap_s = previous_gap_s
    if ended_by == "time" and sent == 0:
        raise UploadTimeError(
            f"the time limit ran out before any page of {program.name} was sent; STOP sent"
        )
    return UploadReport(
        program=program.name,
        page_count=program.page_count,
        passes_completed=passes_done,
        packets_sent=sent,
        elapsed_s=clock.now() - started,
        ended_by=ended_by or "passes",
    )


def _send_pass(
    link: OHCLink,
    packets: list,
    deadline: float | None,
    cancel: Cancel | None,
    progress: Callable[[int], None] | None,
) -> str | None:
    """Send one pass, paced; why it ended early ("time", "cancel"), or None when complete."""
    for packet in packets:
        if deadline is not None and link.clock.now() >= deadline:
            return "time"
        if not link.wait_turn(cancel):
            return "cancel"
        link.send(packet)
        if progress is not None:
            progress(1)
    return None

"""The OHC's firmware as a timed model: serial bytes in, IR messages out to the swarm.

Behaviour modelled from the OHC firmware (kilolib ohc.c) and kilobot-facts.md:
- Packets are found with the firmware's sliding-window rule (``framing.py``), which can also
  accept a window that is not a packet sent, such as one of type 0x55 between two STOPs.
- Every accepted window is a new packet: the receive interrupt copies it to the one-packet
  buffer and the main loop switches on its type, with no default case. So a window of unknown
  type ends a repeat and replaces a waiting packet, and does nothing else (a BOOTPAGE's part
  loop also stops at a new packet, but interrupts are off then, so none can complete). It is
  counted in ``unknown_packets``, apart from the known types in ``packets``.
- FORWARDMSG / FORWARDRAWMSG repeat every ``ir_repeat_s`` until the next packet arrives;
  FORWARDMSGSINGLE goes out once; STOP only ends a repeat; LEDTOGGLE toggles the OHC's LED.
- BOOTPAGE sends 22 BOOTPGM_PAGE parts over ``page_busy_s`` with interrupts off, and GPSFRAME
  one GPS message per non-zero 8-byte entry (up to 16, stopping at the first all-zero one)
  at the same pace. Serial bytes arriving with interrupts off are lost, except the first two,
  which wait in the UART's two-byte receive FIFO. The firmware's 20 ms LED blink after a page
  counts as part of ``page_busy_s`` (22 parts of about 4.4 ms plus the blink make the 117 ms),
  so the OHC is ready for the next packet when ``page_busy_s`` has passed.
- After a single message the LED blinks 6 ms with interrupts on: a packet completed then
  waits, and only the latest one is kept (the firmware has one packet buffer).
Choices where the facts are silent: a pty has no wire time, so bytes arrive when the reader
sees them; a repeated message goes out at least once before the next packet takes over (on
the wire the next packet needs 34 ms, several repeats); the last part of a page carries the
packet's checksum byte and three zero bytes where the firmware reads past its buffer (the
robot never writes those words to flash).
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from . import messages as m
from .framing import SlidingWindow
from .swarm import Swarm

UART_FIFO_BYTES = 2
SINGLE_BLINK_S = 0.006
GPS_ENTRY_BYTES = 8
MAX_CATCH_UP = 200  # repeats delivered at most per step when the service thread lagged


class OHCFirmware:
    """The OHC's receive window, main loop and IR transmitter, driven by ``feed`` and ``advance``."""

    def __init__(
        self,
        swarm: Swarm,
        rng: np.random.Generator,
        ir_loss: float,
        page_busy_s: float,
        ir_repeat_s: float,
    ) -> None:
        self.swarm = swarm
        self.deliver = swarm.receive  # where IR messages go: (message, heard mask, t_s)
        self.rng = rng
        self.ir_loss = ir_loss
        self.page_busy_s = page_busy_s
        self.ir_repeat_s = ir_repeat_s
        self.window = SlidingWindow()
        self.busy_until = -np.inf
        self.free_at = -np.inf
        self.fifo = bytearray()
        self.pending: bytes | None = None
        self.repeat: bytes | None = None
        self.repeat_sent = False
        self.next_repeat = np.inf
        self.burst: list[tuple[float, bytes]] = []
        self.led_on = False
        self.bytes_received = 0
        self.bytes_lost = 0
        self.packets: Counter[str] = Counter()  # accepted windows of known type, by name
        self.unknown_packets = 0  # accepted windows of any other type
        self.packets_overwritten = 0
        self.ir_messages = 0
        self.page_total: int | None = None
        self.pages_sent: set[int] = set()

    # ----- serial side -------------------------------------------------------------------
    def feed(self, data: bytes, t: float) -> None:
        """Serial bytes that arrived at time ``t`` (s); packets found are acted on at once."""
        self.bytes_received += len(data)
        self._decode(data, t)

    def _decode(self, data: bytes, t: float) -> None:
        view = memoryview(data)
        while view:
            if t < self.busy_until:
                kept = view[: max(0, UART_FIFO_BYTES - len(self.fifo))]
                self.fifo += kept
                self.bytes_lost += len(view) - len(kept)
                return
            used, packet = self.window.next_packet(view)
            view = view[used:]
            if packet is not None:
                self._packet(packet, t)

    def _packet(self, packet: bytes, t: float) -> None:
        name = m.PACKET_NAMES.get(packet[1])
        if name is None:
            self.unknown_packets += 1
        else:
            self.packets[name] += 1
        if t < self.free_at:
            if self.pending is not None:
                self.packets_overwritten += 1
            self.pending = packet
            return
        self._handle(packet, t)

    def _handle(self, packet: bytes, t: float) -> None:
        """The firmware's main loop picks up a new packet at time ``t``: any type ends a repeat."""
        if self.repeat is not None and not self.repeat_sent:
            self._transmit(self.repeat, t)
        self.repeat = None
        self.next_repeat = np.inf
        kind = packet[1]
        if kind == m.PACKET_LEDTOGGLE:
            self.led_on = not self.led_on
        elif kind in (m.PACKET_FORWARDMSG, m.PACKET_FORWARDRAWMSG):
            if kind == m.PACKET_FORWARDMSG:
                message = m.ir_message(packet[2:11], packet[11])
            else:
                message = bytes(packet[2:14])
            self._note_upload(message)
            self.repeat, self.repeat_sent, self.next_repeat = message, False, t
        elif kind == m.PACKET_FORWARDMSGSINGLE:
            message = m.ir_message(packet[2:11], packet[11])
            self._note_upload(message)
            self._transmit(message, t)
            self.free_at = t + SINGLE_BLINK_S
        elif kind == m.PACKET_BOOTPAGE:
            self._send_burst(self._page_parts(packet), t)
            self.pages_sent.add(packet[2])
        elif kind == m.PACKET_GPSFRAME:
            self._send_burst(self._gps_messages(packet), t)

    def _note_upload(self, message: bytes) -> None:
        if message[9] == m.MSG_BOOTPGM_SIZE:
            self.page_total = message[0]
        elif message[9] == m.MSG_BOOT:
            self.pages_sent.clear()

    @staticmethod
    def _page_parts(packet: bytes) -> list[bytes]:
        """The 22 BOOTPGM_PAGE messages of a boot page: page, word offset, three words, 0."""
        padded = bytes(packet) + bytes(3)
        return [
            m.ir_message(
                bytes([packet[2], i // 2]) + padded[3 + i : 9 + i] + b"\x00", m.MSG_BOOTPGM_PAGE
            )
            for i in range(0, 128, 6)
        ]

    @staticmethod
    def _gps_messages(packet: bytes) -> list[bytes]:
        """One GPS message per 8-byte entry, up to the first all-zero entry."""
        out = []
        for i in range(2, len(packet) - GPS_ENTRY_BYTES, GPS_ENTRY_BYTES):
            entry = bytes(packet[i : i + GPS_ENTRY_BYTES])
            if not any(entry):
                break
            out.append(m.ir_message(entry + b"\x00", m.MSG_GPS))
        return out

    def _send_burst(self, messages: list[bytes], t: float) -> None:
        spacing = self.page_busy_s / 22
        self.burst = [(t + k * spacing, msg) for k, msg in enumerate(messages)]
        self.busy_until = t + spacing * len(messages)
        self.free_at = self.busy_until
        self.advance(t)

    # ----- IR side -----------------------------------------------------------------------
    def _transmit(self, message: bytes, t: float) -> None:
        """One IR message on the air at time ``t``: each listening robot may miss it."""
        swarm = self.swarm
        swarm.update_sleep(t, carrier=True)
        heard = swarm.listening(t) & (self.rng.random(swarm.n) >= self.ir_loss)
        self.deliver(message, heard, t)
        self.ir_messages += 1
        if message is self.repeat:
            self.repeat_sent = True

    def on_air(self, t: float) -> bool:
        """Whether the OHC is transmitting at time ``t`` (a repeat or a page/GPS burst)."""
        return self.repeat is not None or t < self.busy_until

    def advance(self, t: float) -> None:
        """Run the firmware and the robots up to time ``t`` (s)."""
        while self.burst and self.burst[0][0] <= t:
            when, message = self.burst.pop(0)
            self._transmit(message, when)
        if self.fifo and t >= self.busy_until:
            waiting, self.fifo = bytes(self.fifo), bytearray()
            self._decode(waiting, self.busy_until)
        if self.pending is not None and t >= self.free_at:
            packet, self.pending = self.pending, None
            self._handle(packet, max(self.free_at, self.busy_until))
        if self.repeat is not None:
            if t - self.next_repeat > MAX_CATCH_UP * self.ir_repeat_s:
                self.next_repeat = t - MAX_CATCH_UP * self.ir_repeat_s
            while self.next_repeat <= t:
                self._transmit(self.repeat, self.next_repeat)
                self.next_repeat += self.ir_repeat_s
        self.swarm.step(t, carrier=self.on_air(t))

    def next_event(self) -> float:
        """When the firmware next has something to do (s), or inf."""
        times = [np.inf]
        if self.burst:
            times.append(self.burst[0][0])
        if self.fifo:
            times.append(self.busy_until)
        if self.pending is not None:
            times.append(self.free_at)
        if self.repeat is not None:
            times.append(self.next_repeat)
        return float(min(times))

    @property
    def broadcast(self) -> str | None:
        """The name of the message being repeated, or None."""
        return None if self.repeat is None else m.message_name(self.repeat[9])

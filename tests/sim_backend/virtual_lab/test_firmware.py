"""The OHC firmware model on a virtual clock: repeats, busy periods, lost bytes, one packet
buffer, and windows of unknown type (which end a repeat and do nothing else)."""

from collections import Counter

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from sim_backend.virtual_lab.firmware import OHCFirmware
from sim_backend.virtual_lab.messages import PACKET_NAMES
from sim_backend.virtual_lab.states import IDLE, RUNNING
from sim_backend.virtual_lab.swarm import Swarm
from tests.ohc_protocol.firmware_rule import firmware_rule

from .wire import command, packet

RUN, VOLTAGE, CHARGE = 0x88, 0x87, 0x86


@pytest.fixture
def ohc():
    swarm = Swarm(np.arange(1, 6), np.random.default_rng(0), wake_interval_s=8.0)
    return OHCFirmware(swarm, np.random.default_rng(1), 0.0, page_busy_s=0.117, ir_repeat_s=0.01)


def states(ohc):
    return set(ohc.swarm.state.tolist())


def test_forwarded_message_repeats_every_period_until_stop(ohc):
    ohc.feed(command(RUN), 0.0)
    ohc.advance(1.0)
    assert 100 <= ohc.ir_messages <= 101 and ohc.broadcast == "RUN"
    ohc.feed(packet(0), 1.0)
    sent = ohc.ir_messages
    ohc.advance(3.0)
    assert ohc.ir_messages == sent and ohc.broadcast is None


def test_bytes_during_a_boot_page_are_lost_but_two_wait_in_the_uart(ohc):
    ohc.feed(packet(4, bytes([0]) + bytes(range(128))), 0.0)
    ohc.feed(command(RUN), 0.05)  # interrupts are off until 0.117 s
    assert ohc.bytes_lost == 130 and bytes(ohc.fifo) == command(RUN)[:2]
    ohc.advance(0.2)
    assert ohc.ir_messages == 22 and states(ohc) == {1} and ohc.fifo == bytearray()
    ohc.feed(command(RUN), 0.2)  # the OHC is ready again
    ohc.advance(0.25)
    assert states(ohc) == {4}  # RUNNING (SETUP lasted one step)


def test_gps_frame_is_busy_for_one_slot_per_entry(ohc):
    entries = b"".join((uid).to_bytes(2, "little") + bytes([1, 0, 2, 0, 3, 0]) for uid in (1, 2, 3))
    ohc.feed(packet(5, entries), 0.0)
    assert ohc.busy_until == pytest.approx(3 * 0.117 / 22)
    ohc.advance(1.0)
    assert ohc.ir_messages == 3 and (ohc.swarm.gps_received == [1, 1, 1, 0, 0]).all()


def test_packets_during_a_single_message_blink_wait_and_only_the_latest_is_kept(ohc):
    ohc.feed(packet(6, bytes(9) + bytes([9])), 0.0)  # sent once, then a 6 ms LED blink
    ohc.feed(command(VOLTAGE) + command(CHARGE), 0.001)
    assert ohc.packets_overwritten == 1
    ohc.advance(0.05)
    assert states(ohc) == {5}  # CHARGING; VOLTAGE never went out
    assert (ohc.swarm.messages_received == 1).all()


def test_a_broadcast_cut_short_still_goes_out_once(ohc):
    ohc.feed(command(VOLTAGE) + packet(0), 0.0)
    ohc.advance(0.5)
    assert ohc.ir_messages == 1 and states(ohc) == {2}


def test_two_stops_back_to_back_are_three_windows_and_the_middle_one_changes_nothing(ohc):
    stop = packet(0)
    windows = firmware_rule(stop + stop)
    assert len(windows) == 3 and windows[1][:2] == b"\x55\x55"  # STOP's checksum, then STOP
    ohc.feed(command(RUN), 0.0)
    ohc.advance(0.5)
    assert states(ohc) == {RUNNING}
    ohc.feed(stop + stop, 0.5)
    sent = ohc.ir_messages
    ohc.advance(1.0)
    assert ohc.packets == {"FORWARDMSG": 1, "STOP": 2} and ohc.unknown_packets == 1
    assert states(ohc) == {RUNNING} and ohc.ir_messages == sent and ohc.broadcast is None
    assert not ohc.led_on and ohc.bytes_lost == 0


def test_a_window_of_unknown_type_ends_a_repeat_and_does_nothing_else(ohc):
    ohc.feed(command(RUN), 0.0)
    ohc.advance(0.5)
    sent = ohc.ir_messages
    ohc.feed(packet(0x07, bytes(range(129))), 0.5)
    assert ohc.broadcast is None and ohc.unknown_packets == 1
    ohc.advance(1.0)
    assert ohc.ir_messages == sent and states(ohc) == {RUNNING} and not ohc.led_on
    assert ohc.packets == {"FORWARDMSG": 1}


def test_a_window_of_unknown_type_replaces_a_waiting_packet(ohc):
    ohc.feed(packet(6, bytes(9) + bytes([9])), 0.0)  # sent once, then a 6 ms LED blink
    ohc.feed(command(VOLTAGE) + packet(0x55), 0.001)
    assert ohc.packets_overwritten == 1 and ohc.unknown_packets == 1
    ohc.advance(0.05)
    assert states(ohc) == {IDLE} and ohc.broadcast is None  # VOLTAGE never went out
    assert (ohc.swarm.messages_received == 1).all()


def taken_in(ohc: OHCFirmware) -> tuple[Counter, int]:
    """The windows the firmware model accepted: known types by name, and how many others."""
    return Counter(ohc.packets), ohc.unknown_packets


def reference(stream: bytes) -> tuple[Counter, int]:
    """The windows the byte-by-byte interrupt accepts in ``stream``, counted as ``taken_in``."""
    windows = firmware_rule(stream)
    known = Counter(PACKET_NAMES[w[1]] for w in windows if w[1] in PACKET_NAMES)
    return known, len(windows) - sum(known.values())


kinds = st.sampled_from(sorted(PACKET_NAMES))
no_header = st.binary(max_size=60).map(lambda b: b.replace(b"\x55", b"\x00"))
# Junk and payloads hold no 0x55, so a window can start only at a packet (the packet itself)
# or at a checksum byte that is 0x55. Such a window's type byte is the next one: the next
# packet's header (0x55, as between two STOPs) or the first junk byte, which is never a known
# type here. So every extra window is of unknown type and only ends a repeat.
junk = no_header.map(lambda b: bytes([b[0] | 0x80]) + b[1:] if b else b)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(junk, kinds, no_header), min_size=1, max_size=12))
@example([(b"", 0, b""), (b"", 0, b"")])  # two STOPs: one extra window, of type 0x55
def test_paced_packets_are_all_taken_in(items):
    swarm = Swarm(np.arange(1, 4), np.random.default_rng(0), wake_interval_s=8.0)
    ohc = OHCFirmware(swarm, np.random.default_rng(1), 0.1, page_busy_s=0.117, ir_repeat_s=0.01)
    stream = b""
    for k, (garbage, kind, payload) in enumerate(items):
        ohc.feed(garbage + packet(kind, payload), 0.13 * k)
        ohc.advance(0.13 * k + 0.129)
        stream += garbage + packet(kind, payload)
    assert ohc.bytes_lost == 0
    # Every packet sent is taken in, nothing else of a known type, and exactly as many
    # windows of unknown type as the interrupt, byte by byte, finds in the whole stream.
    sent = Counter(PACKET_NAMES[kind] for _, kind, _ in items)
    assert taken_in(ohc) == reference(stream)
    assert taken_in(ohc)[0] == sent


@settings(max_examples=30, deadline=None)
@given(st.binary(min_size=129, max_size=129), kinds, st.floats(0.0, 0.116))
# The page's tail and the two bytes waiting in the UART can form a window: of a known type
# (here another BOOTPAGE) or of an unknown one (7), which the firmware acts on.
@example(b"\x55\x04" + bytes(127), 4, 0.05)
@example(b"\x55\x07" + bytes(127), 4, 0.05)
def test_any_packet_inside_a_page_busy_time_is_lost(page, kind, delay):
    swarm = Swarm(np.arange(1, 4), np.random.default_rng(0), wake_interval_s=8.0)
    ohc = OHCFirmware(swarm, np.random.default_rng(1), 0.0, page_busy_s=0.117, ir_repeat_s=0.01)
    ohc.feed(packet(4, page), 0.0)
    ohc.feed(packet(kind, bytes(129)), delay)
    ohc.advance(1.0)
    # All but the two bytes in the UART are lost: the interrupt saw the page and those two.
    assert ohc.bytes_lost == 130
    assert taken_in(ohc) == reference(packet(4, page) + packet(kind, bytes(129))[:2])

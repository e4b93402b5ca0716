"""The OHC firmware model on a virtual clock: repeats, busy periods, lost bytes, one packet buffer."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_backend.virtual_lab.firmware import OHCFirmware
from sim_backend.virtual_lab.swarm import Swarm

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


kinds = st.sampled_from([0, 1, 2, 3, 4, 5, 6])
# Bytes without 0x55: the only windows that can match are the packets themselves.
junk = st.binary(max_size=60).map(lambda b: b.replace(b"\x55", b"\x00"))


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(junk, kinds, junk), min_size=1, max_size=12))
def test_paced_packets_are_all_taken_in(items):
    swarm = Swarm(np.arange(1, 4), np.random.default_rng(0), wake_interval_s=8.0)
    ohc = OHCFirmware(swarm, np.random.default_rng(1), 0.1, page_busy_s=0.117, ir_repeat_s=0.01)
    for k, (garbage, kind, payload) in enumerate(items):
        ohc.feed(garbage + packet(kind, payload), 0.13 * k)
        ohc.advance(0.13 * k + 0.129)
    assert ohc.bytes_lost == 0
    assert sum(ohc.packets.values()) == len(items)


@settings(max_examples=30, deadline=None)
@given(st.binary(min_size=129, max_size=129), kinds, st.floats(0.0, 0.116))
def test_any_packet_inside_a_page_busy_time_is_lost(page, kind, delay):
    swarm = Swarm(np.arange(1, 4), np.random.default_rng(0), wake_interval_s=8.0)
    ohc = OHCFirmware(swarm, np.random.default_rng(1), 0.0, page_busy_s=0.117, ir_repeat_s=0.01)
    ohc.feed(packet(4, page), 0.0)
    before = sum(ohc.packets.values())
    ohc.feed(packet(kind, bytes(129)), delay)
    ohc.advance(1.0)
    assert ohc.bytes_lost == 130 and sum(ohc.packets.values()) == before

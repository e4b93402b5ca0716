"""Upload: BOOT, passes of size packet + pages, pacing, cancel, STOP on every way out."""

import threading

import pytest
from pydantic import ValidationError

from ohc_protocol.errors import UploadInterruptedError, UploadTimeError
from ohc_protocol.link import OHCLink
from ohc_protocol.messages import Message, MessageType, boot_size_message
from ohc_protocol.packets import BootPage, ForwardMsg, Stop
from ohc_protocol.program import Program
from ohc_protocol.upload import UploadConfig, pass_floor_s, upload, upload_steps
from tests.ohc_protocol.wire import PtyWire

IMAGE = bytes((7 * i) % 251 for i in range(300))
PROGRAM = Program("test.hex", IMAGE)
BOOT = ForwardMsg(Message.command(MessageType.BOOT))
ONE_PASS = [
    ForwardMsg(boot_size_message(3)),
    *(BootPage(i, PROGRAM.page(i)) for i in range(3)),
]


@pytest.fixture
def wire():
    pty = PtyWire()
    yield pty
    pty.close()


def test_upload_sends_boot_then_passes_then_stop(wire):
    config = UploadConfig(packet_gap_s=0.01, passes=2, bootload_s=0.05)
    counted = []
    with OHCLink(wire.port) as link:
        report = upload(link, PROGRAM, config, progress=counted.append)
    assert wire.packets() == [BOOT, *ONE_PASS, *ONE_PASS, Stop()]
    assert b"".join(p.data for p in ONE_PASS[1:])[: len(IMAGE)] == IMAGE
    assert (report.passes_completed, report.packets_sent, report.ended_by) == (2, 8, "passes")
    assert sum(counted) == 1 + 8 == upload_steps(PROGRAM, config)  # the BOOT phase is a step
    assert counted[0] == 1 and len(counted) == 9


def test_upload_paces_every_packet_including_stop(wire):
    config = UploadConfig(packet_gap_s=0.13, passes=1, bootload_s=0.0)
    with OHCLink(wire.port) as link:
        report = upload(link, PROGRAM, config)
    assert wire.packets() == [*ONE_PASS, Stop()]
    times = [t for t, _ in wire.received]
    assert min(b - a for a, b in zip(times, times[1:], strict=False)) >= 0.12
    assert report.elapsed_s >= pass_floor_s(3, 0.13) - 0.13 - 0.01


def test_stop_keeps_the_hardware_gap_even_after_unpaced_pages(wire):
    with OHCLink(wire.port) as link:
        upload(link, PROGRAM, UploadConfig(packet_gap_s=0.0, passes=1, bootload_s=0.0))
        assert link.packet_gap_s == 0.13  # the link's own pacing is restored
    assert wire.packets() == [*ONE_PASS, Stop()]
    (last_page, _), (stop, _) = wire.received[-2:]
    assert stop - last_page >= 0.12


def test_upload_for_a_time_ends_mid_pass(wire):
    config = UploadConfig(packet_gap_s=0.05, duration_s=0.3, bootload_s=0.0)
    with OHCLink(wire.port) as link:
        report = upload(link, PROGRAM, config)
    packets = wire.packets()
    assert report.ended_by == "time" and packets[-1] == Stop()
    assert 3 <= report.packets_sent <= 8 and len(packets) == report.packets_sent + 1


def test_cancel_ends_with_stop(wire):
    cancelled = threading.Event()

    def progress(_count):
        cancelled.set()

    with OHCLink(wire.port) as link:
        report = upload(
            link,
            PROGRAM,
            UploadConfig(packet_gap_s=0.01, passes=5, bootload_s=0.0),
            progress=progress,
            cancel=cancelled.is_set,
        )
    assert report.ended_by == "cancel" and report.packets_sent == 1
    assert wire.packets() == [ONE_PASS[0], Stop()]


def test_ctrl_c_mid_upload_still_sends_stop(wire):
    def ctrl_c(_count):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt), OHCLink(wire.port) as link:
        upload(link, PROGRAM, UploadConfig(packet_gap_s=0.01, bootload_s=0.0), progress=ctrl_c)
    assert wire.packets() == [ONE_PASS[0], Stop()]


def test_port_vanishing_mid_upload_says_how_far_it_got(wire):
    seen = []

    def vanish_after_pass(count):
        seen.append(count)
        if len(seen) == len(ONE_PASS) + 1:
            wire.vanish()

    expected = pytest.raises(UploadInterruptedError, match="still in their bootloader")
    with expected as error, OHCLink(wire.port) as link:
        upload(
            link,
            PROGRAM,
            UploadConfig(packet_gap_s=0.01, passes=3, bootload_s=0.0),
            progress=vanish_after_pass,
        )
    assert error.value.passes_completed == 1 and error.value.packets_sent == 5
    assert wire.port in str(error.value)


def test_the_time_limit_counts_the_pages_not_the_boot_phase(wire):
    """BOOT is held longer than the whole time limit, and full passes are still sent."""
    config = UploadConfig(packet_gap_s=0.02, duration_s=0.3, bootload_s=0.4)
    counted = []
    with OHCLink(wire.port) as link:
        report = upload(link, PROGRAM, config, progress=counted.append)
    packets = wire.packets()
    assert report.ended_by == "time" and report.passes_completed >= 1
    assert packets[: 1 + len(ONE_PASS)] == [BOOT, *ONE_PASS] and packets[-1] == Stop()
    assert len(packets) == 1 + report.packets_sent + 1
    assert counted[0] == 1 and sum(counted) == 1 + report.packets_sent


def test_a_time_too_short_for_one_pass_is_refused_before_sending(wire):
    floor = pass_floor_s(PROGRAM.page_count, 0.13)
    config = UploadConfig(duration_s=floor * 0.9)
    with OHCLink(wire.port) as link, pytest.raises(UploadTimeError) as error:
        upload(link, PROGRAM, config)
    assert wire.packets() == []
    assert f"duration_s {floor * 0.9:g} s cannot fit one pass of test.hex" in str(error.value)
    assert f"at least {floor:.2f} s at 130 ms apart (packet_gap_s)" in str(error.value)
    with OHCLink(wire.port, packet_gap_s=0.0) as link:  # exactly one pass fits
        report = upload(
            link, PROGRAM, UploadConfig(packet_gap_s=0.01, duration_s=0.04, bootload_s=0)
        )
    assert report.packets_sent >= len(ONE_PASS)


def test_upload_steps_count_boot_and_packets():
    assert upload_steps(PROGRAM, UploadConfig(passes=2)) == 1 + 2 * 4
    assert upload_steps(PROGRAM, UploadConfig(passes=2, bootload_s=0.0)) == 8
    assert upload_steps(PROGRAM, UploadConfig(duration_s=1.3, packet_gap_s=0.13)) == 1 + 11
    assert upload_steps(PROGRAM, UploadConfig(duration_s=1.3, packet_gap_s=0.0)) is None


def test_config_refuses_unknown_keys_and_bad_values():
    with pytest.raises(ValidationError, match="extra"):
        UploadConfig(gap=0.2)
    with pytest.raises(ValidationError, match="passes"):
        UploadConfig(passes=0)
    assert UploadConfig().passes == 3 and not UploadConfig().below_hardware_pacing
    assert UploadConfig(packet_gap_s=0.05).below_hardware_pacing
    assert UploadConfig(duration_s=10).passes is None


def test_passes_needed_known_values():
    from ohc_protocol.upload import passes_needed

    # one page, 5% part loss: a page arrives whole with 0.95^22 = 0.3235 a pass, so 1 - 0.6765^n
    # >= 0.99 needs n = 12; two pages need (1 - 0.6765^n)^2 >= 0.99: n = 14
    assert passes_needed(1, 0.05) == 12
    assert passes_needed(2, 0.05) == 14
    assert passes_needed(2, 0.05, robots=5) == 18  # all five robots, 99% of the time
    assert passes_needed(58, 0.05, robots=10) == 29  # the 58-page program
    assert passes_needed(2, 0.0) == 1  # nothing lost: one pass
    with pytest.raises(ValueError, match="part loss"):
        passes_needed(2, 1.0)

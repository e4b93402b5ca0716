"""The serial link: settings, port discovery, broadcasts always ended by STOP, pacing, failures."""

import socket
import subprocess
import sys

import pytest
import serial
from serial.tools.list_ports_common import ListPortInfo

from ohc_protocol.decoder import decode_stream
from ohc_protocol.errors import (
    LinkLostError,
    LinkOpenError,
    PortNotFoundError,
    PortRefusedError,
)
from ohc_protocol.link import OHCLink
from ohc_protocol.messages import Message, MessageType
from ohc_protocol.packets import ForwardMsg, LedToggle, Stop
from ohc_protocol.ports import find_ohc_port, port_holders
from tests.ohc_protocol.wire import PtyWire

RUN = ForwardMsg(Message.command(MessageType.RUN))


@pytest.fixture
def wire():
    pty = PtyWire()
    yield pty
    pty.close()


def port_info(device, vid=None, pid=None):
    info = ListPortInfo(device, skip_link_detection=True)
    info.vid, info.pid = vid, pid
    return info


def loop_bytes(link: OHCLink) -> bytes:
    return link._serial.read(link._serial.in_waiting)


def test_serial_settings_are_38400_8n1_without_flow_control(wire):
    with OHCLink(wire.port) as link:
        port = link._serial
        assert (port.baudrate, port.bytesize, port.parity, port.stopbits) == (38400, 8, "N", 1)
        assert not (port.xonxoff or port.rtscts or port.dsrdtr)


def test_broadcast_is_followed_by_stop(wire):
    with OHCLink(wire.port, packet_gap_s=0.0) as link:
        assert link.broadcast(RUN.message, 0.05)
        assert link.repeating is None
    assert wire.packets() == [RUN, Stop()]


def test_kept_broadcast_on_loop_leaves_no_stop():
    with OHCLink("loop://", packet_gap_s=0.0) as link:
        link.broadcast(RUN.message, 0.0, keep=True)
        assert link.kept and link.repeating == RUN.TYPE
        assert decode_stream(loop_bytes(link)) == [RUN]
    # close() left it running on purpose: nothing more was written.
    assert link.closed


def test_pause_and_stop_is_wakeup_then_stop(wire):
    with OHCLink(wire.port, packet_gap_s=0.0) as link:
        link.pause_and_stop(0.05)
    assert wire.packets() == [ForwardMsg(Message.command(MessageType.WAKEUP)), Stop()]


def test_unfinished_broadcast_is_stopped_on_close(wire):
    link = OHCLink(wire.port, packet_gap_s=0.0)
    link.send(RUN)
    link.close()
    assert wire.packets() == [RUN, Stop()]


def test_exception_inside_the_block_stops_even_a_kept_broadcast(wire):
    with pytest.raises(RuntimeError), OHCLink(wire.port, packet_gap_s=0.0) as link:
        link.broadcast(RUN.message, 0.0, keep=True)
        raise RuntimeError("trial failed")
    assert wire.packets() == [RUN, Stop()]


def test_ctrl_c_during_a_broadcast_sends_stop(wire):
    def ctrl_c():
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt), OHCLink(wire.port, packet_gap_s=0.0) as link:
        link.broadcast(RUN.message, 5.0, cancel=ctrl_c)
    assert wire.packets() == [RUN, Stop()]


def test_cancelled_broadcast_stops_early_even_with_keep(wire):
    with OHCLink(wire.port, packet_gap_s=0.0) as link:
        assert not link.broadcast(RUN.message, 5.0, keep=True, cancel=lambda: True)
    assert wire.packets() == [RUN, Stop()]


def test_packets_are_paced_start_to_start(wire):
    with OHCLink(wire.port, packet_gap_s=0.13) as link:
        for _ in range(3):
            link.send(LedToggle())
    assert wire.packets() == [LedToggle()] * 3
    times = [t for t, _ in wire.received]
    assert len(times) == 3
    assert min(b - a for a, b in zip(times, times[1:], strict=False)) >= 0.12


def test_port_vanishing_is_a_link_error_naming_the_port(wire):
    link = OHCLink(wire.port, packet_gap_s=0.0)
    link.send(RUN)
    wire.vanish()
    with pytest.raises(LinkLostError, match=f"lost the OHC port {wire.port}"):
        link.send(Stop())
    with pytest.raises(LinkLostError, match="could not send STOP.*still be repeating FORWARDMSG"):
        link.stop_or_explain()
    link.close()  # the failure was reported once; closing a lost link is quiet
    assert link.closed and link.lost


def test_unopenable_port_names_it(tmp_path):
    with pytest.raises(LinkOpenError, match="cannot open serial port .*ttyNOPE"):
        OHCLink(str(tmp_path / "ttyNOPE"))
    with pytest.raises(LinkOpenError, match="nosuch://x"):
        OHCLink("nosuch://x")


HOLD = "import sys, {module}; port = {opener}; print('open', flush=True); sys.stdin.read()"
LOCKING = HOLD.format(module="ohc_protocol.link", opener="ohc_protocol.link.OHCLink(sys.argv[1])")
PLAIN = HOLD.format(module="os", opener="os.open(sys.argv[1], os.O_RDWR | os.O_NOCTTY)")


def holder(code: str, port: str) -> subprocess.Popen:
    """Another process holding ``port`` (until its stdin closes), once it has it open."""
    process = subprocess.Popen(
        [sys.executable, "-c", code, port], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    assert process.stdout.readline() == "open\n"
    return process


def release(*processes: subprocess.Popen) -> None:
    for process in processes:
        process.stdin.close()
        process.wait(timeout=30)


def test_a_second_link_on_a_pty_is_refused_naming_the_holder(wire):
    first = holder(LOCKING, wire.port)
    try:
        with pytest.raises(LinkOpenError) as error:
            OHCLink(wire.port)
        assert str(error.value).startswith(
            f"cannot open serial port {wire.port}: in use by pid {first.pid} ({sys.executable} -c "
        )
        assert str(error.value).endswith("close that station first (one station per OHC)")
    finally:
        release(first)
    with OHCLink(wire.port, packet_gap_s=0.0) as link:  # free once the holder is gone
        link.send(LedToggle())
    assert wire.packets() == [LedToggle()]


def test_the_holder_is_the_locking_process_not_one_that_only_has_it_open(wire):
    """A virtual lab keeps its pty's slave open without a lock: the station holding the lock
    is named; with no lock, whoever has the port open is."""
    plain = holder(PLAIN, wire.port)
    try:
        assert [h.pid for h in port_holders(wire.port)] == [plain.pid]
        locking = holder(LOCKING, wire.port)
        try:
            (found,) = port_holders(wire.port)
            assert found.pid == locking.pid
            assert found.command.startswith(f"{sys.executable} -c import sys, ohc_protocol.link")
        finally:
            release(locking)
    finally:
        release(plain)


def test_finds_the_one_ftdi_port():
    ports = [port_info("/dev/ttyS0"), port_info("/dev/ttyUSB3", 0x0403, 0x6001)]
    assert find_ohc_port(ports) == "/dev/ttyUSB3"


def test_no_ohc_lists_what_is_there():
    ports = [port_info("/dev/ttyS0"), port_info("/dev/ttyACM0", 0x2341, 0x0043)]
    with pytest.raises(
        PortNotFoundError, match=r"no OHC found .*/dev/ttyS0; /dev/ttyACM0 2341:0043"
    ):
        find_ohc_port(ports)
    with pytest.raises(PortNotFoundError, match="serial ports present: none"):
        find_ohc_port([])


def test_several_ohcs_are_listed():
    ports = [port_info(f"/dev/ttyUSB{i}", 0x0403, 0x6001) for i in range(2)]
    with pytest.raises(
        PortNotFoundError, match=r"2 possible OHCs found \(/dev/ttyUSB0, /dev/ttyUSB1\)"
    ):
        find_ohc_port(ports)


def test_loop_url_reads_back_exact_bytes():
    with OHCLink("loop://", packet_gap_s=0.0) as link:
        link.send(LedToggle())
        assert loop_bytes(link) == LedToggle().encode()
    assert isinstance(serial.serial_for_url("loop://"), serial.SerialBase)


@pytest.mark.parametrize("scheme", ["spy", "SPY", "hwgrep", "alt", "cp2110"])
def test_urls_a_lab_does_not_need_are_refused_and_write_nothing(wire, tmp_path, scheme):
    kept = tmp_path / "notes.txt"
    kept.write_text("a file spy:// would truncate\n")
    with pytest.raises(PortRefusedError) as refusal:
        OHCLink(f"{scheme}://{wire.port}?file={kept}", packet_gap_s=0.0)
    assert f"{scheme.lower()}:// is not allowed" in str(refusal.value)
    assert "loop://, socket://, rfc2217://" in str(refusal.value)
    assert kept.read_text() == "a file spy:// would truncate\n"
    assert wire.packets() == []


def test_a_file_that_is_not_a_device_is_refused(tmp_path):
    kept = tmp_path / "calibration.json"
    kept.write_text("{}")
    with pytest.raises(PortRefusedError, match="calibration.json refused: not a serial device"):
        OHCLink(str(kept))
    assert kept.read_text() == "{}"


def test_a_socket_url_reaches_an_ohc_behind_a_network_serial_server():
    with socket.create_server(("127.0.0.1", 0)) as server:
        url = f"socket://127.0.0.1:{server.getsockname()[1]}"
        with OHCLink(url, packet_gap_s=0.0) as link:
            peer, _ = server.accept()
            link.send(LedToggle())
        with peer:
            peer.settimeout(5.0)
            wanted, received = LedToggle().encode(), b""
            while len(received) < len(wanted) and (data := peer.recv(64)):
                received += data
            assert received == wanted

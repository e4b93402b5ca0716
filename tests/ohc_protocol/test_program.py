"""Intel-HEX programs laid out in pages, with the refusals the robots need."""

import pytest
from intelhex import IntelHex

from ohc_protocol.errors import ProgramError
from ohc_protocol.messages import MessageType
from ohc_protocol.packets import BootPage, ForwardMsg
from ohc_protocol.program import Program, load_hex


def write_hex(path, segments):
    """Write an Intel-HEX file with ``{address: bytes}`` segments; return the path."""
    hexfile = IntelHex()
    for address, data in segments.items():
        hexfile.frombytes(data, offset=address)
    hexfile.write_hex_file(str(path))
    return path


def test_image_with_gaps_is_zero_filled(tmp_path):
    path = write_hex(tmp_path / "p.hex", {0: b"\x0c\x94", 300: b"\xaa\xbb"})
    program = load_hex(path)
    assert program.name == "p.hex"
    assert program.image == b"\x0c\x94" + bytes(298) + b"\xaa\xbb"
    assert program.page_count == 3
    assert program.page(2) == bytes(300 - 256) + b"\xaa\xbb" + bytes(128 - 46)


def test_pass_packets_announce_the_size_then_every_page(tmp_path):
    image = bytes(range(256)) * 2
    program = load_hex(write_hex(tmp_path / "p.hex", {0: image}))
    size, *pages = program.pass_packets()
    assert isinstance(size, ForwardMsg)
    assert size.message.type == MessageType.BOOTPGM_SIZE and size.message.data[0] == 4
    assert pages == [BootPage(i, image[i * 128 : (i + 1) * 128]) for i in range(4)]


def test_full_image_is_220_pages_and_one_byte_more_is_refused(tmp_path):
    full = load_hex(write_hex(tmp_path / "full.hex", {0: bytes(28159) + b"\x01"}))
    assert full.page_count == 220
    with pytest.raises(ProgramError, match=r"big.hex: the program is 28,161 bytes.*at most 28,160"):
        load_hex(write_hex(tmp_path / "big.hex", {0: b"\x01", 28160: b"\x02"}))


def test_data_in_the_bootloader_is_refused(tmp_path):
    path = write_hex(tmp_path / "boot.hex", {0: b"\x01", 0x7000: b"\x02\x03"})
    with pytest.raises(
        ProgramError, match=r"boot.hex: data at 0x7000..0x7001 lies in the robots' bootloader"
    ):
        load_hex(path)


def test_empty_file_is_refused(tmp_path):
    path = tmp_path / "empty.hex"
    path.write_text(":00000001FF\n")
    with pytest.raises(ProgramError, match="empty.hex: the program is empty"):
        load_hex(path)


def test_malformed_record_is_reported_with_its_line(tmp_path):
    path = write_hex(tmp_path / "bad.hex", {0: bytes(range(64))})
    lines = path.read_text().splitlines()
    lines[2] = lines[2][:-2] + ("00" if lines[2][-2:] != "00" else "01")
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ProgramError, match=r"bad.hex: not a valid Intel-HEX file: .*line 3"):
        load_hex(path)


def test_binary_file_is_refused_with_its_line(tmp_path):
    path = tmp_path / "prog.bin"
    path.write_bytes(b":00000001FF\n\xff\xfe\x00")
    with pytest.raises(ProgramError, match=r"prog.bin: line 2: not ASCII text \(byte 0xff\)"):
        load_hex(path)


def test_missing_file_names_the_file(tmp_path):
    with pytest.raises(
        ProgramError, match=r"cannot read Intel-HEX program .*nope.hex: No such file"
    ):
        load_hex(tmp_path / "nope.hex")


def test_image_is_checked_when_built_directly():
    with pytest.raises(ProgramError, match="direct: the program is empty"):
        Program("direct", b"")

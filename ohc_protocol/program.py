"""Programs for the robots: an Intel-HEX image laid out in 128-byte flash pages.

The image runs from address 0; bytes the file leaves unset are 0. The robots' bootloader
starts at 0x7000 and takes at most 220 pages (28,160 bytes). kilogui computes the page count
as size // 128 + 1, which adds an all-zero page when the size is a multiple of 128; this
module sends ceil(size / 128) pages, the same count otherwise, so a full image is 220 pages.
"""

from __future__ import annotations

import hashlib
import io
import math
from dataclasses import dataclass
from pathlib import Path

from intelhex import IntelHex, IntelHexError

from ohc_protocol.errors import ProgramError
from ohc_protocol.files import read_text_file
from ohc_protocol.messages import boot_size_message
from ohc_protocol.packets import MAX_PAGES, PAGE_SIZE, BootPage, ForwardMsg, Packet

BOOTLOADER_ADDRESS = 0x7000
MAX_PROGRAM_BYTES = MAX_PAGES * PAGE_SIZE


@dataclass(frozen=True)
class Program:
    """A program image for the robots (``image`` starts at flash address 0)."""

    name: str
    image: bytes

    def __post_init__(self) -> None:
        check_image(self.image, where=self.name)
        object.__setattr__(self, "image", bytes(self.image))

    @property
    def page_count(self) -> int:
        """Number of 128-byte pages sent (and announced in the size packet)."""
        return math.ceil(len(self.image) / PAGE_SIZE)

    @property
    def sha256(self) -> str:
        """Hex SHA-256 of the image, zero-padded to whole pages (what the robots' flash holds)."""
        return hashlib.sha256(self.padded()).hexdigest()

    def padded(self) -> bytes:
        """The image padded with zeros to a whole number of pages."""
        return self.image.ljust(self.page_count * PAGE_SIZE, b"\0")

    def page(self, index: int) -> bytes:
        """The 128 bytes of page ``index``."""
        return self.padded()[index * PAGE_SIZE : (index + 1) * PAGE_SIZE]

    def pass_packets(self) -> list[Packet]:
        """One upload pass: the BOOTPGM_SIZE message, then every page as a BOOTPAGE."""
        padded = self.padded()
        pages = [
            BootPage(i, padded[i * PAGE_SIZE : (i + 1) * PAGE_SIZE]) for i in range(self.page_count)
        ]
        return [ForwardMsg(boot_size_message(self.page_count)), *pages]


def check_image(image: bytes, *, where: str) -> None:
    """Refuse an image the robots cannot take: empty, or larger than 28,160 bytes."""
    if len(image) == 0:
        raise ProgramError(f"{where}: the program is empty (no data records)")
    if len(image) > MAX_PROGRAM_BYTES:
        raise ProgramError(
            f"{where}: the program is {len(image):,} bytes (data up to 0x{len(image) - 1:04X}); "
            f"the robots take at most {MAX_PROGRAM_BYTES:,} bytes ({MAX_PAGES} pages)"
        )


def _hex_error_message(where: str, error: IntelHexError) -> str:
    line = getattr(error, "line", None)
    text = str(error)
    if line and f"line {line}" not in text:
        text = f"line {line}: {text}"
    return f"{where}: not a valid Intel-HEX file: {text}"


def load_hex(path: str | Path) -> Program:
    """Read an Intel-HEX file into a Program, with the refusals of ``check_image``.

    Data at or above the bootloader (0x7000) is refused; a malformed record is reported with
    its line number, a missing or unreadable file names the file.
    """
    path = Path(path)
    decoded = read_text_file(path, what="Intel-HEX program", error=ProgramError, encoding="ascii")
    return parse_hex(decoded, path.name, where=str(path))


def parse_hex(text: str, name: str, *, where: str | None = None) -> Program:
    """An Intel-HEX text (a file a browser sent, say) as the Program ``name``; the refusals
    of ``load_hex``, each naming ``where`` (default: ``name``)."""
    where = where or name
    hexfile = IntelHex()
    try:
        hexfile.loadhex(io.StringIO(text))
    except IntelHexError as error:
        raise ProgramError(_hex_error_message(where, error)) from None
    addresses = hexfile.addresses()
    if not addresses:
        raise ProgramError(f"{where}: the program is empty (no data records)")
    top = addresses[-1]
    if top >= BOOTLOADER_ADDRESS:
        first = next(a for a in addresses if a >= BOOTLOADER_ADDRESS)
        raise ProgramError(
            f"{where}: data at 0x{first:04X}..0x{top:04X} lies in the robots' bootloader "
            f"(0x{BOOTLOADER_ADDRESS:04X} and up); the robots cannot take it"
        )
    hexfile.padding = 0
    image = hexfile.tobinstr(start=0, size=top + 1)
    return Program(name, image)

"""Stand-in images for programs whose C build does not exist yet.

A stand-in is a valid Intel-HEX image of two pages, unique per program name: an AVR
``rjmp .`` at the reset vector (a real robot that gets one just halts with its motors off),
then the program's name as text and filler drawn from the name's hash. The virtual lab knows
it by its hash like any other image, so uploads can be rehearsed before the C programs exist.
"""

from __future__ import annotations

import hashlib
import io
from pathlib import Path

from intelhex import IntelHex

PAGE_BYTES = 128
STAND_IN_PAGES = 2
HALT = bytes([0xFF, 0xCF])  # rjmp . (jump to itself), little-endian


MARK = b"kilostation stand-in image for "


def is_stand_in(image: bytes) -> bool:
    """Whether ``image`` is a stand-in (any program's): the halt, then the stand-in's text."""
    return bytes(image[: len(HALT) + len(MARK)]) == HALT + MARK


def stand_in_image(name: str) -> bytes:
    """The stand-in image of program ``name``: 256 bytes, the same for the same name."""
    text = MARK + name.encode()
    size = STAND_IN_PAGES * PAGE_BYTES
    filler = b""
    digest = hashlib.sha256(name.encode()).digest()
    while len(filler) < size:
        filler += digest
        digest = hashlib.sha256(digest).digest()
    head = HALT + text
    return head + filler[: size - len(head)]


def stand_in_hex(name: str) -> str:
    """The stand-in image as Intel-HEX text."""
    hexfile = IntelHex()
    hexfile.frombytes(stand_in_image(name), offset=0)
    out = io.StringIO()
    hexfile.write_hex_file(out, byte_count=16)
    return out.getvalue()


def write_stand_in(name: str, path: Path) -> Path:
    """Write program ``name``'s stand-in image to ``path`` (Intel HEX)."""
    path.write_text(stand_in_hex(name))
    return path

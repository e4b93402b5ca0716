"""Paths and the AVR toolchain for the firmware tests."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

FIRMWARE = Path(__file__).resolve().parents[2] / "firmware"
PROGRAMS = (
    "pvm",
    "cpvm",
    "s_cpvm",
    "cs_cpvm",
    "rw_pvm",
    "calibration",
    "survey",
    "placement",
    "hello",
)
EM_AVR = 83  # ELF e_machine of Atmel AVR

needs_avr = pytest.mark.skipif(
    shutil.which("avr-gcc") is None,
    reason="avr-gcc not found: firmware compile-check skipped (install gcc-avr avr-libc binutils-avr)",
)


def elf_machine(path: Path) -> int:
    """The e_machine field of an ELF file (little-endian, offset 18)."""
    head = path.read_bytes()[:20]
    assert head[:4] == b"\x7fELF", f"{path} is not an ELF file"
    return int.from_bytes(head[18:20], "little")


def kilolib_double(folder: Path) -> Path:
    """A checkout-shaped folder with kilolib.h and a Makefile that builds build/kilolib.a from
    tests/firmware/kilolib_double.c (a link-time double, not kilolib)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "kilolib.h").write_text(f'#include "{FIRMWARE / "include" / "kilolib.h"}"\n')
    source = Path(__file__).with_name("kilolib_double.c")
    (folder / "Makefile").write_text(
        "build/kilolib.a:\n"
        "\tmkdir -p build\n"
        f"\tavr-gcc -mmcu=atmega328p -Os -I. -c {source} -o build/double.o\n"
        "\tavr-ar rcs build/kilolib.a build/double.o\n"
    )
    return folder

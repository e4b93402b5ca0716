"""Building the emulation tests' AVR programs, and skipping in one line without the tools."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from sim_backend.emulation.binding import missing

AVR = Path(__file__).resolve().parent / "avr"
FIRMWARE_INCLUDE = Path(__file__).resolve().parents[3] / "firmware" / "include"

_problem = missing()
needs_emulation = pytest.mark.skipif(
    _problem is not None or shutil.which("avr-gcc") is None,
    reason=_problem
    or "avr-gcc not found: emulation tests skipped (install gcc-avr avr-libc binutils-avr)",
)


def build(folder: Path, name: str, **defines: int) -> bytes:
    """The flash image (raw bytes from 0x0000) of ``avr/<name>.c`` built with ``defines``."""
    elf = folder / f"{name}.elf"
    flags = [f"-D{key}={value}" for key, value in defines.items()]
    subprocess.run(
        ["avr-gcc", "-mmcu=atmega328p", "-Os", "-DF_CPU=8000000UL", "-I", str(FIRMWARE_INCLUDE)]
        + flags
        + [str(AVR / f"{name}.c"), "-o", str(elf)],
        check=True,
        capture_output=True,
    )
    image = folder / f"{name}.bin"
    subprocess.run(
        ["avr-objcopy", "-O", "binary", "-R", ".eeprom", str(elf), str(image)],
        check=True,
        capture_output=True,
    )
    return image.read_bytes()

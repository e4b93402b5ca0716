"""One source, two targets: every station program builds for the ATmega328P and for the host."""

from __future__ import annotations

import subprocess

import pytest

from sim_backend.native.build import CACHE_ENV, build_library, elf_sections
from tests.firmware.helpers import EM_AVR, FIRMWARE, PROGRAMS, elf_machine, needs_avr

AVR_FLAGS = ["-mmcu=atmega328p", "-DF_CPU=8000000UL", "-Os", "-std=gnu99"]


@needs_avr
@pytest.mark.parametrize("name", PROGRAMS)
def test_a_program_builds_for_the_robot_and_for_the_simulator(name, tmp_path, monkeypatch):
    source = FIRMWARE / f"{name}.c"
    avr_object = tmp_path / f"{name}.o"
    subprocess.run(
        ["avr-gcc", *AVR_FLAGS, "-I", str(FIRMWARE / "include"), "-c", str(source)]
        + ["-o", str(avr_object)],
        check=True,
    )
    assert elf_machine(avr_object) == EM_AVR
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "cache"))
    library = build_library(source)
    sections = {s.name for s in elf_sections(library)}
    assert "kilo_robot" in sections, "the host build gathers the robot's globals"
    assert elf_machine(library) != EM_AVR

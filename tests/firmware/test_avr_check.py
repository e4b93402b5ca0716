"""`make -C firmware check`: every program compiles for the ATmega328P against our kilolib.h."""

from __future__ import annotations

import subprocess

from tests.firmware.helpers import EM_AVR, FIRMWARE, PROGRAMS, elf_machine, needs_avr


@needs_avr
def test_every_program_compiles_for_the_atmega328p(tmp_path):
    done = subprocess.run(
        ["make", "-C", str(FIRMWARE), "check", f"BUILD={tmp_path}"],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    assert "warning" not in done.stderr, done.stderr
    for name in PROGRAMS:
        obj = tmp_path / "check" / f"{name}.o"
        assert elf_machine(obj) == EM_AVR, name


@needs_avr
def test_a_name_kilolib_does_not_declare_fails_the_check(tmp_path):
    source = tmp_path / "src"
    subprocess.run(["cp", "-r", str(FIRMWARE), str(source)], check=True)
    hello = source / "hello.c"
    hello.write_text(hello.read_text().replace("spinup_motors();", "spin_up_motors();"))
    done = subprocess.run(
        ["make", "-C", str(source), "check", f"BUILD={tmp_path / 'build'}"],
        capture_output=True,
        text=True,
    )
    assert done.returncode != 0
    assert "spin_up_motors" in done.stderr


def test_building_images_without_kilolib_says_what_to_do(tmp_path):
    done = subprocess.run(
        ["make", "-C", str(FIRMWARE), f"BUILD={tmp_path}", "KILOLIB="],
        capture_output=True,
        text=True,
    )
    assert done.returncode != 0
    assert "KILOLIB is not set" in done.stderr
    assert "make check" in done.stderr

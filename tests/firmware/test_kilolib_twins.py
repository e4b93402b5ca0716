"""kilolib's facts in C and in Python: each header and its Python twin hold the same values,
and the C sources take them from the headers, not as bare numbers."""

from __future__ import annotations

import re
from pathlib import Path

from ohc_protocol import kilolib
from ohc_protocol.messages import DATA_BYTES
from tests.firmware.helpers import FIRMWARE

ROOT = FIRMWARE.parent
INCLUDE = FIRMWARE / "include"
RUNTIME = ROOT / "sim_backend" / "native" / "runtime"
C_SOURCES = sorted([*FIRMWARE.glob("*.c"), *RUNTIME.glob("*.c"), *RUNTIME.glob("*.h")])
# An EEPROM address written as a number: an index (e[0xB0]) or a pointer ((uint8_t *)0x05).
BARE_ADDRESS = re.compile(
    r"\[\s*0x(?:01|05|09|0C|14|20|21|50|51|90|B0|B1)\b|\(\s*u?int\d+_t\s*\*\s*\)\s*0x", re.I
)


def defines(header: Path) -> dict[str, int]:
    """The integer #defines of a header (decimal or hex values)."""
    found = re.findall(r"^#define (\w+) (0x[0-9A-Fa-f]+|\d+)\b", header.read_text(), re.M)
    return {name: int(value, 0) for name, value in found}


def included(path: Path) -> set[str]:
    """The quoted #includes of a C file, and theirs (found beside it or in firmware/include)."""
    names: set[str] = set()
    todo = [path]
    while todo:
        text = todo.pop().read_text()
        for name in re.findall(r'^#include "([^"]+)"', text, re.M):
            if name not in names:
                names.add(name)
                todo += [d / name for d in (path.parent, INCLUDE) if (d / name).is_file()][:1]
    return names


def test_the_eeprom_map_header_and_its_python_twin_agree():
    python = {
        name: value
        for name, value in vars(kilolib).items()
        if name.startswith("EEPROM_") and isinstance(value, int)
    }
    assert defines(INCLUDE / "eeprom_map.h") == python


def test_kilolib_h_has_the_python_tick_rate_and_message_length():
    header = INCLUDE / "kilolib.h"
    assert defines(header)["TICKS_PER_SEC"] == kilolib.TICKS_PER_SECOND
    message_t = re.search(r"typedef struct[^{]*\{([^}]*)\}\s*message_t;", header.read_text())
    data = re.search(r"uint8_t data\[(\d+)\];", message_t.group(1))
    assert int(data.group(1)) == DATA_BYTES


def test_c_sources_take_eeprom_addresses_from_the_map():
    bare = {
        f"{path.relative_to(ROOT)}:{number}": line.strip()
        for path in C_SOURCES
        for number, line in enumerate(path.read_text().splitlines(), 1)
        if BARE_ADDRESS.search(line)
    }
    assert not bare, f"EEPROM addresses as bare numbers (use eeprom_map.h): {bare}"
    readers = [
        p for p in C_SOURCES if re.search(r"\bkilo_uid\s*=|eeprom_update_byte", p.read_text())
    ]
    assert {p.name for p in readers} >= {"robot.c", "calibration.c"}
    for path in readers:
        assert "eeprom_map.h" in included(path), path.name

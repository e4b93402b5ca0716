"""The station's C programs (firmware/) and their built images.

``build_images(kilolib)`` runs ``make -C firmware KILOLIB=...`` into the build folder and
records each image's SHA-256 in the folder's manifest (``programs.json``); the registry
reads the manifest, so a built image replaces its program's stand-in. The build folder is
firmware/build unless $KILOSTATION_FIRMWARE_BUILD names another.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

from ohc_protocol.errors import OHCError
from ohc_protocol.files import load_json_file
from ohc_protocol.program import load_hex
from sim_backend.errors import SimError

FIRMWARE = Path(__file__).resolve().parents[2] / "firmware"
BUILD_ENV = "KILOSTATION_FIRMWARE_BUILD"
MANIFEST = "programs.json"


class FirmwareBuildError(SimError):
    """The firmware cannot be built: no toolchain, no kilolib checkout, or a failed make."""


@dataclass(frozen=True)
class BuiltImage:
    """One program's image as ``programs build`` registered it."""

    name: str
    source: Path  # the C program
    hex_path: Path
    sha256: str
    pages: int


def build_dir() -> Path:
    """The folder the images are built into and the registry reads."""
    return Path(os.environ.get(BUILD_ENV) or FIRMWARE / "build")


def read_manifest(folder: Path | None = None) -> dict[str, BuiltImage]:
    """The registered builds by program name (empty when nothing was built)."""
    folder = build_dir() if folder is None else Path(folder)
    path = folder / MANIFEST
    if not path.is_file():
        return {}
    data = load_json_file(path, what="build manifest", error=FirmwareBuildError)
    try:
        entries = data["programs"]
        return {
            name: BuiltImage(
                name, FIRMWARE / e["source"], folder / e["hex"], e["sha256"], int(e["pages"])
            )
            for name, e in entries.items()
        }
    except (ValueError, KeyError, TypeError) as error:
        raise FirmwareBuildError(f"{path}: not a build manifest ({error}); build again") from None


def build_images(
    kilolib: str | Path, sources: dict[str, str], folder: Path | None = None
) -> list[BuiltImage]:
    """Build every program's image against a kilolib checkout and register the hashes.

    ``sources`` maps program names to their C files in firmware/ (e.g. "cs-cpvm": "cs_cpvm.c").
    """
    folder = (build_dir() if folder is None else Path(folder)).resolve()
    kilolib = Path(kilolib).expanduser().resolve()
    if not (kilolib / "kilolib.h").is_file():
        raise FirmwareBuildError(f"--kilolib {kilolib}: not a kilolib checkout (no kilolib.h)")
    if shutil.which("avr-gcc") is None:
        raise FirmwareBuildError(
            "avr-gcc not found: building images needs gcc-avr, avr-libc and binutils-avr"
        )
    done = subprocess.run(
        ["make", "-C", str(FIRMWARE), f"KILOLIB={kilolib}", f"BUILD={folder}"],
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:
        tail = "\n".join((done.stderr or done.stdout).strip().splitlines()[-15:])
        raise FirmwareBuildError(f"make -C firmware KILOLIB={kilolib} failed:\n{tail}")
    built = []
    for name, source in sources.items():
        hex_path = folder / f"{Path(source).stem}.hex"
        try:
            program = load_hex(hex_path)
        except (OHCError, FileNotFoundError) as error:
            raise FirmwareBuildError(f"program {name!r}: {error}") from None
        built.append(
            BuiltImage(name, FIRMWARE / source, hex_path, program.sha256, program.page_count)
        )
    manifest = {
        "kilolib": str(kilolib),
        "programs": {
            b.name: {
                "source": b.source.name,
                "hex": b.hex_path.name,
                "sha256": b.sha256,
                "pages": b.pages,
            }
            for b in built
        },
    }
    (folder / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n")
    return built

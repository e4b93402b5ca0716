"""simavr through cffi: the board glue (``board.c``) compiled against libsimavr at first use.

The compiled module is cached on disk like the host programs (``sim_backend.native.build``):
under ``$KILOSTATION_NATIVE_CACHE`` or the user's cache folder, keyed by the glue's source,
simavr's headers and cffi's version, so a change of any builds it afresh. Without simavr's
headers or library, ``load()`` raises ``EmulationUnavailable`` with one line saying what to
install.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import shutil
import sys
import tempfile
from functools import cache
from pathlib import Path

from sim_backend.errors import SimError
from sim_backend.native.build import cache_root

PACKAGE = Path(__file__).resolve().parent
GLUE = PACKAGE / "board.c"
SIMAVR_INCLUDE = Path("/usr/include/simavr")
MODULE = "_kilobot_board"
INSTALL_HINT = "install simavr and libsimavr-dev (Debian: apt-get install simavr libsimavr-dev)"

DECLARATIONS = """
typedef struct kb_board kb_board;
kb_board *kb_new(void);
void kb_free(kb_board *board);
void kb_load(kb_board *board, const uint8_t *flash, uint32_t flash_size,
             const uint8_t *eeprom, uint32_t eeprom_size);
void kb_read_flash(kb_board *board, uint8_t *out, uint32_t size);
void kb_read_eeprom(kb_board *board, uint8_t *out, uint32_t size);
void kb_read_eeproms(kb_board **boards, int n, const uint8_t *selected, uint8_t *out,
                     uint32_t size);
void kb_set_inputs(kb_board **boards, int n, const int16_t *light, const int16_t *battery);
uint64_t kb_run(kb_board **boards, int n, const uint8_t *active, uint64_t target,
                uint64_t quantum);
void kb_set_cycle(kb_board *board, uint64_t cycle);
uint64_t kb_cycle(kb_board *board);
int kb_state(kb_board *board);
uint32_t kb_pc(kb_board *board);
void kb_outputs(kb_board **boards, int n, uint8_t *motors, uint8_t *led);
uint8_t kb_read_data(kb_board *board, uint16_t address);
uint64_t kb_run_alone(kb_board *board, uint64_t cycles);
"""


class EmulationUnavailable(SimError):
    """The emulated robots cannot run here: simavr, its headers or cffi is missing."""


def missing() -> str | None:
    """One line naming what emulation lacks on this machine, or None when it can run."""
    if importlib.util.find_spec("cffi") is None:
        return "emulated robots need the Python package cffi (pip install cffi)"
    if not (SIMAVR_INCLUDE / "sim_avr.h").is_file():
        return f"emulated robots need simavr's headers: {INSTALL_HINT}"
    if not any(Path(d).glob("libsimavr.so*") for d in _library_dirs()):
        return f"emulated robots need simavr's library: {INSTALL_HINT}"
    return None


def _library_dirs() -> list[str]:
    return ["/usr/lib/x86_64-linux-gnu", "/usr/lib/aarch64-linux-gnu", "/usr/lib", "/usr/local/lib"]


def build_key() -> str:
    """What the compiled module depends on: the glue, simavr's headers, cffi and Python."""
    import cffi

    digest = hashlib.sha256()
    digest.update(f"{cffi.__version__} {sys.version} {DECLARATIONS}".encode())
    digest.update(GLUE.read_bytes())
    for header in sorted(SIMAVR_INCLUDE.rglob("*.h")):
        digest.update(header.name.encode() + header.read_bytes())
    return digest.hexdigest()[:32]


def _build(folder: Path) -> None:
    """Compile the glue into ``folder`` (a fresh, private folder)."""
    import cffi

    ffi = cffi.FFI()
    ffi.cdef(DECLARATIONS)
    ffi.set_source(
        MODULE,
        GLUE.read_text(),
        include_dirs=[str(SIMAVR_INCLUDE)],
        libraries=["simavr"],
        extra_compile_args=["-O2"],
    )
    try:
        ffi.compile(tmpdir=str(folder), verbose=False)
    except Exception as error:  # cffi raises distutils' errors
        raise EmulationUnavailable(
            f"the simavr board glue did not compile ({error}): {INSTALL_HINT}"
        ) from error


@cache
def load():
    """The compiled module (``ffi``, ``lib``): from the cache, else built now."""
    problem = missing()
    if problem is not None:
        raise EmulationUnavailable(problem)
    final = cache_root() / f"simavr-{build_key()}"
    if not any(final.glob(f"{MODULE}*.so")):
        cache_root().mkdir(parents=True, exist_ok=True)
        work = Path(tempfile.mkdtemp(dir=cache_root(), prefix="build-simavr-"))
        try:
            _build(work)
            for leftover in work.glob(f"{MODULE}.[co]"):
                leftover.unlink()
            try:
                os.replace(work, final)
            except OSError:  # another process built it meanwhile
                if not any(final.glob(f"{MODULE}*.so")):
                    raise
        finally:
            shutil.rmtree(work, ignore_errors=True)
    path = next(final.glob(f"{MODULE}*.so"))
    spec = importlib.util.spec_from_file_location(MODULE, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module

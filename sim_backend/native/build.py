"""Building a kilolib program for the host: the program and the runtime in one shared library.

The program is compiled with the system C compiler against firmware/include (our kilolib.h)
and this package's host headers, with SIMULATOR defined (Kilombo's convention) and its
``main`` renamed so the runtime can boot each robot. Every writable section of the program
and of runtime/robot.c (kilolib's globals) is renamed into one section, ``kilo_robot``: the
robot image the driver swaps per robot. Libraries are cached on disk by the hash of the
preprocessed program, the runtime's sources and the compiler (rebuilt when any changes), and
loaded once per process per worker-thread copy (a copy's robot section holds one robot).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import re
import shutil
import struct
import subprocess
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from sim_backend.errors import SimError
from sim_backend.programs.builds import FIRMWARE

PACKAGE = Path(__file__).resolve().parent
RUNTIME = PACKAGE / "runtime"
HOST_INCLUDE = PACKAGE / "include"
FIRMWARE_INCLUDE = FIRMWARE / "include"
PRELUDE = HOST_INCLUDE / "kilo_host_prelude.h"
CACHE_ENV = "KILOSTATION_NATIVE_CACHE"
ROBOT_SECTION = "kilo_robot"
ABI_VERSION = 1
COMPILE_FLAGS = ("-std=gnu11", "-O3", "-fno-plt", "-fPIC", "-fno-common", "-fvisibility=hidden")
HOST_DEFINES = ("-DSIMULATOR", "-DKILO_HOST")
RUNTIME_SOURCES = ("robot.c", "driver.c", "crc.c", "json.c")
_IDENTIFIER = re.compile(r"^[A-Za-z_]\w*$")
_VALUE = re.compile(r"^-?\w+$")
# ELF section flags and types.
SHF_WRITE, SHF_ALLOC, SHF_TLS = 0x1, 0x2, 0x400
SHT_NOBITS = 8
# Writable sections the loader owns; never part of the robot image.
LOADER_SECTIONS = (".init_array", ".fini_array", ".preinit_array", ".ctors", ".dtors", ".got")


class NativeBuildError(SimError):
    """A program that cannot be built for the host (no compiler, or its compile errors)."""


def find_compiler() -> str:
    """The C compiler: $CC, else cc, gcc or clang on the PATH."""
    names = [os.environ["CC"]] if os.environ.get("CC") else ["cc", "gcc", "clang"]
    for name in names:
        found = shutil.which(name)
        if found:
            return found
    raise NativeBuildError(
        f"no C compiler found (looked for {', '.join(names)}): running a C program in the "
        "simulator builds it with the system compiler; install gcc or set CC"
    )


def find_tool(compiler: str, name: str) -> str:
    """A binutils tool (objcopy) next to the compiler, or on the PATH."""
    beside = Path(compiler).with_name(name)
    found = str(beside) if beside.exists() else shutil.which(name)
    if not found:
        raise NativeBuildError(f"{name} not found: building C programs for the host needs binutils")
    return found


def define_flags(defines: Mapping[str, object]) -> list[str]:
    """``-DNAME=VALUE`` for compile-time options; names and values are checked."""
    flags = []
    for name, value in sorted(defines.items()):
        if not _IDENTIFIER.match(name):
            raise NativeBuildError(f"compile-time option {name!r} is not a C identifier")
        text = str(int(value)) if isinstance(value, bool) else str(value)
        if not _VALUE.match(text):
            raise NativeBuildError(
                f"compile-time option {name}={value!r}: give a number or a C identifier"
            )
        flags.append(f"-D{name}={text}")
    return flags


def program_flags(defines: Mapping[str, object]) -> list[str]:
    """How a program is compiled for the host (without the source and output)."""
    return [
        *COMPILE_FLAGS,
        *HOST_DEFINES,
        "-Dmain=kilo_program_main",
        "-include",
        str(PRELUDE),
        "-I",
        str(HOST_INCLUDE),
        "-I",
        str(FIRMWARE_INCLUDE),
        *define_flags(defines),
    ]


def runtime_flags() -> list[str]:
    return [*COMPILE_FLAGS, *HOST_DEFINES, "-I", str(HOST_INCLUDE), "-I", str(FIRMWARE_INCLUDE)]


def cache_root() -> Path:
    """Where built libraries live: $KILOSTATION_NATIVE_CACHE, else the user's cache folder."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "kilostation" / "native"


def _run(command: list[str], what: str) -> str:
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        raise NativeBuildError(f"{what}:\n{done.stderr.strip()}")
    return done.stdout


def build_key(compiler: str, source: Path, defines: Mapping[str, object]) -> str:
    """The cache key: the preprocessed program, the runtime's files, the compiler and flags."""
    flags = program_flags(defines)
    preprocessed = _run(
        [compiler, *flags, "-E", str(source)], f"{source}: does not compile for the host"
    )
    digest = hashlib.sha256()
    version = subprocess.run([compiler, "--version"], capture_output=True, text=True).stdout
    for part in (f"abi {ABI_VERSION}", version, " ".join(flags), preprocessed):
        digest.update(part.encode())
    # the runtime includes firmware headers too (kilolib.h, eeprom_map.h)
    runtime_files = [*RUNTIME.glob("*"), *HOST_INCLUDE.rglob("*.h"), *FIRMWARE_INCLUDE.glob("*.h")]
    for path in sorted(runtime_files):
        if path.is_file():
            digest.update(path.name.encode() + path.read_bytes())
    return digest.hexdigest()[:32]


@dataclass(frozen=True)
class Section:
    """One section of an ELF object file."""

    name: str
    flags: int
    nobits: bool


def elf_sections(path: Path) -> list[Section]:
    """The sections of a 64-bit little-endian ELF object (names, flags, NOBITS)."""
    data = path.read_bytes()
    if data[:4] != b"\x7fELF" or data[4] != 2 or data[5] != 1:
        raise NativeBuildError(f"{path}: not a 64-bit little-endian ELF object")
    shoff = struct.unpack_from("<Q", data, 0x28)[0]
    shentsize, shnum, shstrndx = struct.unpack_from("<HHH", data, 0x3A)
    headers = [struct.unpack_from("<IIQQQQ", data, shoff + k * shentsize) for k in range(shnum)]
    names_offset = headers[shstrndx][4]

    def name_at(offset: int) -> str:
        end = data.index(b"\0", names_offset + offset)
        return data[names_offset + offset : end].decode()

    return [Section(name_at(h[0]), h[2], h[1] == SHT_NOBITS) for h in headers[1:]]


def gather_robot_image(objcopy: str, obj: Path, source: Path) -> None:
    """Rename the object's writable sections into the robot section (in place)."""
    args = []
    for section in elf_sections(obj):
        writable = section.flags & SHF_WRITE and section.flags & SHF_ALLOC
        if not writable or section.name.startswith(LOADER_SECTIONS):
            continue
        if section.flags & SHF_TLS:
            raise NativeBuildError(
                f"{source}: thread-local variables ({section.name}) are not supported"
            )
        if section.nobits:
            args += ["--set-section-flags", f"{section.name}=alloc,load,contents,data"]
        args += ["--rename-section", f"{section.name}={ROBOT_SECTION}"]
    if args:
        _run([objcopy, *args, str(obj)], f"{obj}: cannot gather the robot image")


def _compile_and_link(
    compiler: str, objcopy: str, source: Path, defines: Mapping[str, object], work: Path
) -> None:
    """Compile the program and the runtime in ``work`` and link work/program.so."""
    program = work / "program.o"
    _run(
        [compiler, *program_flags(defines), "-c", str(source), "-o", str(program)],
        f"{source}: does not compile for the host",
    )
    gather_robot_image(objcopy, program, source)
    objects = [program]
    for name in RUNTIME_SOURCES:
        obj = work / f"{Path(name).stem}.o"
        _run(
            [compiler, *runtime_flags(), "-c", str(RUNTIME / name), "-o", str(obj)],
            f"runtime {name} does not compile",
        )
        if name == "robot.c":
            gather_robot_image(objcopy, obj, RUNTIME / name)
        objects.append(obj)
    done = subprocess.run(
        [compiler, "-shared", "-Wl,--no-undefined", "-o", str(work / "program.so")]
        + [str(o) for o in objects]
        + ["-lm", "-lpthread"],
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:
        if "kilo_program_main" in done.stderr:
            raise NativeBuildError(f"{source}: the program has no main()")
        raise NativeBuildError(f"{source}: does not link for the host:\n{done.stderr.strip()}")
    (work / "source.txt").write_text(f"{source.resolve()}\n{' '.join(define_flags(defines))}\n")
    for obj in objects:
        obj.unlink()


def build_library(source: Path, defines: Mapping[str, object] | None = None) -> Path:
    """The host library of ``source`` with ``defines``: from the cache, else built now."""
    source = Path(source)
    defines = dict(defines or {})
    if not source.is_file():
        raise NativeBuildError(f"no C program at {source}")
    if not FIRMWARE_INCLUDE.is_dir():
        raise NativeBuildError(f"the firmware headers are missing: {FIRMWARE_INCLUDE}")
    compiler = find_compiler()
    key = build_key(compiler, source, defines)
    final = cache_root() / key
    library = final / "program.so"
    if library.is_file():
        return library
    objcopy = find_tool(compiler, "objcopy")
    cache_root().mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(dir=cache_root(), prefix="build-"))
    try:
        _compile_and_link(compiler, objcopy, source, defines, work)
        try:
            os.replace(work, final)
        except OSError:  # another process built the same library meanwhile
            if not library.is_file():
                raise
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return library


def library_copy(library: Path, index: int) -> Path:
    """Copy ``index`` of a library (0 is the library): each copy has its own robot section."""
    if index == 0:
        return library
    copy = library.with_name(f"program.{index}.so")
    if not copy.is_file():
        scratch = copy.with_name(f".{copy.name}.{os.getpid()}")
        shutil.copyfile(library, scratch)
        os.replace(scratch, copy)
    return copy


@dataclass(frozen=True)
class Library:
    """One loaded copy of a program's host library and its entry points."""

    path: Path
    cdll: ctypes.CDLL
    step: int  # address of kh_step_run
    after_motion: int  # address of kh_after_motion_run
    pristine: bytes  # the robot image as loaded, before any robot ran
    userdata_size: int

    def function(self, name: str, restype, *argtypes):
        """A ctypes function of the library with its signature set."""
        fn = getattr(self.cdll, name)
        fn.restype = restype
        fn.argtypes = argtypes
        return fn


_LOADED: dict[Path, Library] = {}


def load_library(path: Path) -> Library:
    """Load one library copy (once per process) and read its robot image as loaded."""
    path = Path(path)
    if path in _LOADED:
        return _LOADED[path]
    cdll = ctypes.CDLL(str(path))
    cdll.kh_abi_version.restype = ctypes.c_int64
    if cdll.kh_abi_version() != ABI_VERSION:
        raise NativeBuildError(f"{path}: built for another runtime version; delete {path.parent}")
    cdll.kh_image_size.restype = ctypes.c_int64
    cdll.kh_image_base.restype = ctypes.c_void_p
    cdll.kh_userdata_size.restype = ctypes.c_int64
    size = cdll.kh_image_size()
    pristine = ctypes.string_at(cdll.kh_image_base(), size) if size else b""
    library = Library(
        path=path,
        cdll=cdll,
        step=ctypes.cast(cdll.kh_step_run, ctypes.c_void_p).value,
        after_motion=ctypes.cast(cdll.kh_after_motion_run, ctypes.c_void_p).value,
        pristine=pristine,
        userdata_size=cdll.kh_userdata_size(),
    )
    _LOADED[path] = library
    return library


def load_program(source: Path, defines: Mapping[str, object] | None, copies: int) -> list[Library]:
    """``copies`` loaded copies of a program's library (built or taken from the cache)."""
    library = build_library(source, defines)
    return [load_library(library_copy(library, k)) for k in range(max(1, copies))]

"""The program registry: bundles by name and by image hash, built-in and from users' TOML files.

A user adds a program with a small TOML file::

    name = "random-walk"
    hex = "build/random_walk.hex"          # relative to the TOML file
    controller = "my_lab.walk:RandomWalk"  # a Controller class or factory, called with options
    description = "wanders and says its uid"
    [options]                              # keyword arguments for the controller
    turn_ticks = 40

or, for a program in C, ``c_source = "random_walk.c"`` (relative to the TOML file) instead of
``controller``: the simulator then runs the C source itself (sim_backend/native), with
``[options]`` as its compile-time options. An ``[led_states]`` table names the program's
states by the kilolib colour its LED shows in them (``"RGB(0,1,0)" = "forward"``;
sim_backend.programs.led_states), so a camera's trial reads the program's state.

The station's own programs are built in: the four thesis controllers and RW-PVM (simulated by
the vectorised Python controllers, or by their C sources), the calibration, survey and
placement programs and a minimal example (simulated by their C sources). Their images are the ones
``kilostation programs build`` built from firmware/ when it has run, stand-ins before.

Files are found in the directories and files named by ``--programs`` options and by the
``KILOSTATION_PROGRAMS`` environment variable (paths separated like PATH). The virtual lab
runs an uploaded image's controller when the image's SHA-256 (over whole pages, as the robots'
flash holds it) matches a bundle; an unknown image runs nothing.
"""

from __future__ import annotations

import difflib
import hashlib
import importlib
import inspect
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from ohc_protocol.errors import OHCError
from ohc_protocol.files import describe_problems, load_toml_file, validate_file
from ohc_protocol.program import Program, load_hex
from sim_backend.controllers.interface import Controller
from sim_backend.errors import SimError
from sim_backend.programs.builds import FIRMWARE, read_manifest
from sim_backend.programs.led_states import PVM_FAMILY_LED_STATES, check_led_states, led_state_codes

IMAGES = Path(__file__).parent / "images"
ENV_VAR = "KILOSTATION_PROGRAMS"
PVM_FACTORY = "sim_backend.controllers.pvm:pvm_controller"
NATIVE_PVM_FACTORY = "sim_backend.native.thesis:native_pvm_controller"
C_PROGRAM_FACTORY = "sim_backend.native.controller:c_program"


class ProgramRegistryError(SimError):
    """A program that is unknown, or a program file that cannot be read."""


@dataclass(frozen=True)
class ProgramBundle:
    """One program: its name, image file, the simulator's controller and its options."""

    name: str
    hex_path: Path
    controller: str  # "module:callable" returning a Controller when called with ``options``
    options: Mapping[str, Any] = field(default_factory=dict)
    description: str = ""
    source: str = "built-in"
    c_source: Path | None = None  # the C program the image is built from
    c_controller: str | None = None  # "module:callable" of the simulator running the C source
    c_options: Mapping[str, Any] = field(default_factory=dict)  # its options
    expected_sha256: str | None = None  # the hash ``programs build`` registered for the image
    led_states: Mapping[str, str] = field(default_factory=dict)  # "RGB(r,g,b)" -> state name

    @cached_property
    def program(self) -> Program:
        """The Intel-HEX image as the station uploads it."""
        try:  # a missing, unreadable or malformed image is a ProgramError naming the file
            program = Program(self.name, load_hex(self.hex_path).image)
        except OHCError as error:
            raise ProgramRegistryError(f"program {self.name!r} ({self.source}): {error}") from None
        if self.expected_sha256 and program.sha256 != self.expected_sha256:
            raise ProgramRegistryError(
                f"program {self.name!r}: {self.hex_path} changed since `kilostation programs "
                "build` registered it; run it again"
            )
        return program

    @property
    def image_kind(self) -> str:
        """'built' (from its C source by ``programs build``), 'stand-in' or 'file'."""
        if self.expected_sha256:
            return "built"
        return "stand-in" if self.hex_path.parent == IMAGES else "file"

    @property
    def sha256(self) -> str:
        """The image's hash over whole pages: what a robot that holds it hashes to."""
        return self.program.sha256

    def make_controller(self, **overrides: Any) -> Controller:
        """A fresh simulator controller for this program (options, then ``overrides``)."""
        return self._instantiate(self.controller, {**self.options, **overrides})

    def state_names(self) -> tuple[str, ...]:
        """What the codes of the program's state mean (its simulator controller's names)."""
        return tuple(getattr(self.make_controller(), "state_names", ()))

    def make_c_controller(self, **overrides: Any) -> Controller:
        """The simulator running the program's C source (its options, then ``overrides``)."""
        if self.c_controller is None:
            raise ProgramRegistryError(f"program {self.name!r} has no C source to run")
        return self._instantiate(self.c_controller, {**self.c_options, **overrides})

    def check_options(self, overrides: Mapping[str, Any], where: str) -> None:
        """Refuse, before any work, simulator options (``where``: the spec's table) that the
        controller does not take: a Python controller is made once; the compiled ones (which
        build C) have their factory's arguments checked."""
        if self.controller in (C_PROGRAM_FACTORY, NATIVE_PVM_FACTORY):
            factory = _import_callable(self.controller, f"program {self.name!r}")
            try:
                inspect.signature(factory).bind(**{**self.options, **overrides})
            except TypeError as error:
                raise ProgramRegistryError(
                    f"{where}: program {self.name!r}'s controller {error}"
                ) from None
            return
        try:
            self.make_controller(**overrides)
        except ProgramRegistryError as error:
            raise ProgramRegistryError(f"{where}: {error}") from None

    def _instantiate(self, spec: str, options: Mapping[str, Any]) -> Controller:
        factory = _import_callable(spec, f"program {self.name!r}")
        try:
            controller = factory(**options)
        except ValidationError as error:  # a ValueError: its problems on one line
            raise ProgramRegistryError(
                f"program {self.name!r}: {spec} refused its options: {describe_problems(error)}"
            ) from None
        except (TypeError, ValueError) as error:
            raise ProgramRegistryError(
                f"program {self.name!r}: {spec} refused its options: {error}"
            ) from None
        if not isinstance(controller, Controller):
            raise ProgramRegistryError(
                f"program {self.name!r}: {spec} gave a {type(controller).__name__}, "
                "not a Controller"
            )
        return controller


class ProgramFile(BaseModel):
    """A user's program file (TOML): name, image, controller, options, description."""

    model_config = ConfigDict(extra="forbid", frozen=True, title="program file")

    name: str = Field(min_length=1, pattern=r"^[A-Za-z0-9_.-]+$")
    hex: str = Field(min_length=1)
    controller: str | None = Field(None, pattern=r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$")
    c_source: str | None = Field(None, min_length=1)
    description: str = ""
    options: dict[str, Any] = Field(default_factory=dict)
    led_states: dict[str, str] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _controller_or_c_source(self) -> ProgramFile:
        if self.controller is None and self.c_source is None:
            raise ValueError("give controller (a Python controller) or c_source (a C program)")
        return self

    @field_validator("led_states")
    @classmethod
    def _kilolib_colours(cls, value: dict[str, str]) -> dict[str, str]:
        led_state_codes(value)  # a ValueError names the colour
        return value


class ProgramRegistry:
    """Bundles by name (unique) and by image hash."""

    def __init__(self, bundles: Iterable[ProgramBundle] = ()) -> None:
        self._by_name: dict[str, ProgramBundle] = {}
        for bundle in bundles:
            self.add(bundle)

    def add(self, bundle: ProgramBundle) -> None:
        """Register ``bundle``; a second program of the same name is refused."""
        if bundle.name in self._by_name:
            other = self._by_name[bundle.name]
            raise ProgramRegistryError(
                f"program {bundle.name!r} ({bundle.source}) is already registered ({other.source})"
            )
        self._by_name[bundle.name] = bundle

    def __iter__(self):
        return iter(self._by_name.values())

    def __len__(self) -> int:
        return len(self._by_name)

    def __contains__(self, name: object) -> bool:
        return name in self._by_name

    def names(self) -> list[str]:
        """Program names, in registration order."""
        return list(self._by_name)

    def get(self, name: str) -> ProgramBundle:
        """The bundle named ``name``; an unknown name says which names are close."""
        try:
            return self._by_name[name]
        except KeyError:
            close = difflib.get_close_matches(name, self.names(), n=1)
            hint = (
                f"; did you mean {close[0]!r}?" if close else f"; known: {', '.join(self.names())}"
            )
            raise ProgramRegistryError(f"unknown program {name!r}{hint}") from None

    def with_c_program(self, name_or_path: str) -> tuple[ProgramRegistry, ProgramBundle]:
        """The registry and the bundle a user means by a program name or a C source file.

        A registered name is that program. A C file runs its own source in the simulator: a
        built-in program's source (e.g. firmware/cs_cpvm.c) with that program's C controller,
        any other with the generic one; it is registered as ``<file name>`` with a stand-in
        image of its own, so an upload of it selects it.
        """
        if not name_or_path.lower().endswith(".c"):
            return self, self.get(name_or_path)
        path = Path(name_or_path).expanduser().resolve()
        if not path.is_file():
            raise ProgramRegistryError(f"--program: no C program at {name_or_path}")
        known = next((b for b in self if b.c_source and b.c_source.resolve() == path), None)
        name = path.name
        if name in self:
            return self, self.get(name)
        controller = known.c_controller if known else C_PROGRAM_FACTORY
        options = dict(known.c_options) if known else {"source": str(path), "name": name}
        bundle = ProgramBundle(
            name=name,
            hex_path=_stand_in_for(name, path),
            controller=controller,
            options=options,
            description=f"{known.description} (its C source)" if known else f"C program {path}",
            source=str(path),
            c_source=path,
            c_controller=controller,
            c_options=options,
            led_states=dict(known.led_states) if known else {},
        )
        return ProgramRegistry([*self, bundle]), bundle

    def by_hash(self, sha256: str) -> ProgramBundle | None:
        """The bundle whose image hashes to ``sha256``, or None for an unknown image."""
        return self._hashes().get(sha256)

    def _hashes(self) -> dict[str, ProgramBundle]:
        table: dict[str, ProgramBundle] = {}
        for bundle in self._by_name.values():
            try:
                table.setdefault(bundle.sha256, bundle)
            except ProgramRegistryError:
                continue  # a bundle whose image is missing cannot match any robot's flash
        return table


def _stand_in_for(name: str, source: Path) -> Path:
    """A stand-in image file for a C program run from its source (in the native cache)."""
    from sim_backend.native.build import cache_root
    from sim_backend.programs.stand_in import write_stand_in

    folder = cache_root() / "stand-ins"
    folder.mkdir(parents=True, exist_ok=True)
    digest = hashlib.sha256(str(source).encode()).hexdigest()[:12]
    return write_stand_in(name, folder / f"{name}-{digest}.hex")


def _import_callable(spec: str, where: str):
    module_name, _, attribute = spec.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as error:
        raise ProgramRegistryError(f"{where}: cannot import {module_name}: {error}") from None
    try:
        return getattr(module, attribute)
    except AttributeError:
        raise ProgramRegistryError(f"{where}: {module_name} has no {attribute!r}") from None


THESIS_PROGRAMS = (
    ("pvm", "pvm.c", "PVM: inertia only (the thesis's first controller)"),
    ("cpvm", "cpvm.c", "CPVM: adds the robot's own memory"),
    ("s-cpvm", "s_cpvm.c", "S-CPVM: adds neighbours' knowledge (success spreads to within 40 mm)"),
    ("cs-cpvm", "cs_cpvm.c", "CS-CPVM: as S-CPVM, with cumulative success from tick 3500"),
    ("rw-pvm", "rw_pvm.c", "RW-PVM: a roulette wheel picks momentum, memory or a neighbour"),
)
# Station programs the virtual lab runs as vectorised Python stand-ins of their C source
# (they write the swarm's EEPROM images; the C source runs with make_c_controller).
PYTHON_STATION_PROGRAMS = {
    "calibration": "sim_backend.controllers.calibration:calibration_program",
    "survey": "sim_backend.controllers.survey:survey_program",
    "placement": "sim_backend.controllers.placement:placement_program",
}
STATION_PROGRAMS = (
    (
        "calibration",
        "calibration.c",
        "writes motor values, uid and IR tables to EEPROM; motion checks",
    ),
    ("survey", "survey.c", "every robot broadcasts its uid; a listener prints what it hears"),
    ("placement", "placement.c", "addressed timed moves (left, right, straight): `place`"),
    ("hello", "hello.c", "a minimal example: drives and turns by turns, says its uid"),
)


def program_sources() -> dict[str, str]:
    """The built-in programs' C files in firmware/, by program name."""
    return {name: file for name, file, _ in (*THESIS_PROGRAMS, *STATION_PROGRAMS)}


def _image(name: str, built) -> tuple[Path, str | None]:
    """The program's built image and its registered hash, else its stand-in."""
    if name in built and built[name].hex_path.is_file():
        return built[name].hex_path, built[name].sha256
    return IMAGES / f"{name}.hex", None


def builtin_registry() -> ProgramRegistry:
    """The station's own programs: the thesis controllers and RW-PVM, calibration, survey,
    placement, hello."""
    built = read_manifest()
    bundles = []
    for name, file, description in THESIS_PROGRAMS:
        hex_path, sha = _image(name, built)
        bundles.append(
            ProgramBundle(
                name=name,
                hex_path=hex_path,
                controller=PVM_FACTORY,
                options={"algorithm": name},
                description=description,
                c_source=FIRMWARE / file,
                c_controller=NATIVE_PVM_FACTORY,
                c_options={"algorithm": name},
                expected_sha256=sha,
                led_states=PVM_FAMILY_LED_STATES,
            )
        )
    for name, file, description in STATION_PROGRAMS:
        hex_path, sha = _image(name, built)
        c_options = {"source": str(FIRMWARE / file), "name": name}
        python = PYTHON_STATION_PROGRAMS.get(name)
        bundles.append(
            ProgramBundle(
                name=name,
                hex_path=hex_path,
                controller=python or C_PROGRAM_FACTORY,
                options={} if python else c_options,
                description=description,
                c_source=FIRMWARE / file,
                c_controller=C_PROGRAM_FACTORY,
                c_options=c_options,
                expected_sha256=sha,
            )
        )
    return ProgramRegistry(bundles)


def load_program_file(path: Path) -> ProgramBundle:
    """A bundle from a user's program TOML file; a bad file is one error naming it."""
    data = load_toml_file(path, what="program file", error=ProgramRegistryError)
    spec = validate_file(ProgramFile, data, path, what="program file", error=ProgramRegistryError)
    if spec.controller is not None:  # a controller module that is missing: now, not mid-trial
        _import_callable(spec.controller, f"program file {path}: controller")
    bundle = _file_bundle(spec, path)
    if spec.led_states:  # names the program does not have: now, not when a trial is read
        try:
            check_led_states(spec.led_states, bundle.state_names())
        except ValueError as error:
            raise ProgramRegistryError(f"program file {path}: led_states: {error}") from None
    return bundle


def _file_bundle(spec: ProgramFile, path: Path) -> ProgramBundle:
    """The bundle a validated program file describes. A C program's ``led_states`` are its
    states: the simulator names the program's state by the colour it shows."""
    if spec.c_source is None:
        return ProgramBundle(
            name=spec.name,
            hex_path=(path.parent / spec.hex).resolve(),
            controller=spec.controller,
            options=dict(spec.options),
            description=spec.description,
            source=str(path),
            led_states=dict(spec.led_states),
        )
    c_source = (path.parent / spec.c_source).resolve()
    c_options: dict[str, Any] = {
        "source": str(c_source),
        "defines": dict(spec.options),
        "name": spec.name,
    }
    if spec.led_states:
        names = tuple(dict.fromkeys(spec.led_states.values()))
        codes = led_state_codes(spec.led_states)
        c_options["colour_states"] = {code: names.index(n) for code, n in codes.items()}
        c_options["state_names"] = names
    return ProgramBundle(
        name=spec.name,
        hex_path=(path.parent / spec.hex).resolve(),
        controller=spec.controller or C_PROGRAM_FACTORY,
        options=dict(spec.options) if spec.controller else c_options,
        description=spec.description,
        source=str(path),
        c_source=c_source,
        c_controller=C_PROGRAM_FACTORY,
        c_options=c_options,
        led_states=dict(spec.led_states),
    )


def program_files(paths: Iterable[str | Path]) -> list[Path]:
    """Every ``*.toml`` in the given directories, and the given files, in a stable order."""
    found: list[Path] = []
    for entry in paths:
        path = Path(entry)
        if path.is_dir():
            found.extend(sorted(path.glob("*.toml")))
        elif path.is_file():
            found.append(path)
        else:
            raise ProgramRegistryError(f"programs: no such file or directory: {path}")
    return found


def load_registry(paths: Iterable[str | Path] = (), *, environ: Mapping[str, str] | None = None):
    """The built-in programs plus users' program files (``paths``, then $KILOSTATION_PROGRAMS)."""
    environ = os.environ if environ is None else environ
    extra = [p for p in environ.get(ENV_VAR, "").split(os.pathsep) if p]
    registry = builtin_registry()
    for path in program_files([*paths, *extra]):
        registry.add(load_program_file(path))
    return registry

"""Command-line options: one way to check every number a user types, and to name it in errors.

Two parts, used by every command (and by any new one):

1. Numbers. Every numeric argument takes ``type=`` one of the validators below (never the
   bare ``int`` or ``float``)::

       parser.add_argument("--duration", type=positive_seconds, default=None)
       parser.add_argument("--robots", type=integer(1, MAX_WORLD_ROBOTS))
       parser.add_argument("--noise", type=NumberList(non_negative_float))

   A validator refuses text that is not a number, NaN, infinities and values out of its range;
   argparse turns the refusal into one line naming the option (``argument --duration: must be
   a number of seconds > 0 and <= 1e+07, got '-1'``) and exit status 2, before any work. The
   presets: ``positive_int``, ``non_negative_int``, ``seed``, ``positive_float``,
   ``non_negative_float``, ``probability``, ``seconds``, ``positive_seconds``,
   ``milliseconds`` (typed in ms, returned in s), ``positive_mm``, ``non_negative_mm``;
   ``integer()`` and ``number()`` make others, ``NumberList`` comma-separated lists.

2. Models. A command that fills a pydantic model from options (and perhaps a file) builds it
   with ``build_model`` and a table field -> option for the fields the options set; a
   refusal then names the option the user typed (``--gap-ms: ...``), not the field
   (``packet_gap_s``), and a field that came from a file is named by file and key. Options
   override the same settings read from a file.

3. Choices. An option several commands share is added by one function here, so it reads
   and checks the same everywhere: ``add_detector_option(parser)`` gives ``--detector``
   (aruco, apriltag3 or auto), the tag detector of every command that finds tags;
   ``add_backend_option`` gives ``--backend`` and ``add_swarm_options`` how a swarm is
   reached (``--lab``, ``--port``, ``--camera``, ``--calibration``, ``--roster``,
   ``--time-scale``), which ``swarm_options(args)`` hands to ``station.backend.read_swarm``,
   the one opener's reader (it refuses an option that does not fit the backend).

A new command also: reads each user file through ``ohc_protocol.files`` (``type=Path`` for
the argument), checks its output with ``station.outputs`` after its options and files and
before its work, and gets rows in the tables of ``tests/station/test_options_property.py``
and ``tests/station/test_outputs.py`` (their first tests fail until it does).

Limits that mirror a model's (the most robots a world holds) are named here once; a test
checks them against the models.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from ohc_protocol.kilolib import TICKS_PER_SECOND
from station.errors import StationError

MAX_INT = 2**63 - 1  # every integer option fits an int64 column and numpy's index types
MAX_SECONDS = 1e7  # about 116 days: a longer time is a typo (and overflows timers)
MAX_WORLD_ROBOTS = 10_000  # sim_backend.world.config.WorldConfig.robots
MAX_LAB_ROBOTS = 1000  # sim_backend.virtual_lab.config.VirtualLabConfig.robots
MAX_PACKET_GAP_MS = 10_000.0  # ohc_protocol.upload.UploadConfig.packet_gap_s, in ms
MAX_TIME_SCALE = 1000.0  # ohc_protocol.clock.MAX_SCALE: lab seconds per wall second
MAX_CAMERA_FPS = float(TICKS_PER_SECOND)  # virtual_lab.lab.LiveLabConfig.camera_fps: a frame a tick
DETECTORS = ("aruco", "apriltag3", "auto")  # vision_tracker.tag_detector.DETECTORS
DETECTOR_OPTIONS = {"detector": "--detector", "family": "--family"}  # DetectorConfig fields

Model = TypeVar("Model")


class OptionError(StationError):
    """An option's value (or a combination of options) is wrong; the message names the option."""


@dataclass(frozen=True)
class Number:
    """An argparse ``type=``: text -> an int or a finite float in [low, high] (open ends if asked).

    ``scale`` converts the typed unit to the one returned (ms typed, s returned: 0.001);
    ``what`` names the value in messages ("a motor value") instead of "an integer".
    """

    integer: bool
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    unit: str = ""
    scale: float = 1.0
    base: int = 10
    what: str = ""

    @property
    def __name__(self) -> str:  # argparse names a type by it in some messages
        return self.describe()

    def __call__(self, text: str) -> int | float:
        value = self._parse(text)
        if value is None or not self.accepts(value):
            hidden = self.integer and self.high == MAX_INT and value is not None
            limit = f" (at most {MAX_INT})" if hidden and value > MAX_INT else ""
            nan = ", which is not a number" if value is not None and math.isnan(value) else ""
            raise argparse.ArgumentTypeError(f"must be {self.describe()}{limit}, got {text!r}{nan}")
        return value * self.scale if self.scale != 1.0 else value

    def _parse(self, text: str) -> int | float | None:
        try:
            return int(text, self.base) if self.integer else float(text)
        except ValueError:
            return None

    def accepts(self, value: float) -> bool:
        """True if ``value`` (in the typed unit) is in range; NaN and infinities never are."""
        if not math.isfinite(value):
            return False
        if self.low is not None and (value <= self.low if self.low_open else value < self.low):
            return False
        return self.high is None or value <= self.high

    def describe(self) -> str:
        """What the option takes, e.g. ``a number of seconds > 0 and <= 1e+07``."""
        what = self.what or ("an integer" if self.integer else "a number")
        if self.unit:
            what += f" of {self.unit}"
        high = None if self.integer and self.high == MAX_INT else self.high
        if self.low is not None and high is not None and not self.low_open:
            return f"{what} in {self.low:g}..{high:g}"
        bounds = []
        if self.low is not None:
            bounds.append(f"{'>' if self.low_open else '>='} {self.low:g}")
        if high is not None:
            bounds.append(f"<= {high:g}")
        return " ".join([what, " and ".join(bounds)]).strip()


def integer(low: int = 0, high: int = MAX_INT, *, base: int = 10, what: str = "") -> Number:
    """An integer option in low..high (``base=0`` also takes 0x.. hex)."""
    return Number(True, low, high, base=base, what=what)


def number(
    low: float | None = None,
    high: float | None = None,
    *,
    low_open: bool = False,
    unit: str = "",
    scale: float = 1.0,
) -> Number:
    """A finite number option in [low, high] ((low, high] with ``low_open``)."""
    return Number(False, low, high, low_open=low_open, unit=unit, scale=scale)


positive_int = integer(1)
non_negative_int = integer(0)
seed = integer(0)  # numpy takes no negative seeds
DEFAULT_SEED = 0  # every command's --seed default (the models' too), but the demo's scenario
positive_float = number(0.0, low_open=True)
non_negative_float = number(0.0)
probability = number(0.0, 1.0)
seconds = number(0.0, MAX_SECONDS, unit="seconds")
positive_seconds = number(0.0, MAX_SECONDS, low_open=True, unit="seconds")
milliseconds = number(0.0, MAX_PACKET_GAP_MS, unit="milliseconds", scale=1e-3)
positive_mm = number(0.0, low_open=True, unit="mm")
non_negative_mm = number(0.0, unit="mm")
time_scale = number(0.0, MAX_TIME_SCALE, low_open=True, unit="lab seconds per wall second")
camera_fps = number(0.0, MAX_CAMERA_FPS, low_open=True, unit="frames per lab second")


def add_programs_option(parser: argparse.ArgumentParser, help: str | None = None) -> None:
    """Add ``--programs PATH`` (repeatable): program files or folders to register."""
    parser.add_argument(
        "--programs",
        action="append",
        type=Path,
        default=[],
        metavar="PATH",
        help=help or "program file or folder to register (repeatable)",
    )


def add_backend_option(
    parser: argparse.ArgumentParser, help: str, *, required: bool = True
) -> None:
    """Add ``--backend sim|virtual|real`` (the opener's names; a wrong one is refused by it,
    saying which was meant). With ``--lab`` it may be left out: ``resolve_backend`` (the CLI
    calls it after parsing) takes the one the lab file implies; without either a ``required``
    backend is asked for."""
    from station.backend.names import BACKEND_NAMES  # the names only: nothing loaded

    parser.add_argument(
        "--backend",
        default=None,
        metavar="|".join(BACKEND_NAMES),
        help=f"{help} (default with --lab: virtual, or real for a lab file of hardware)",
    )
    parser.set_defaults(backend_required=required)


def resolve_backend(args: argparse.Namespace) -> None:
    """Set ``args.backend`` from ``--lab`` when it was left out (``virtual``, or ``real`` for
    a lab file with ``"hardware": true``); a missing backend where the command needs it is
    one line (``read_swarm`` refuses the contradictions: ``sim`` with a lab file, ``virtual``
    on a lab file of hardware). Commands without ``add_backend_option`` are left alone."""
    if not hasattr(args, "backend_required"):
        return
    lab = getattr(args, "lab", None)
    if lab is not None and args.backend is None:
        from sim_backend.virtual_lab.labfile import load_lab_file

        args.backend = load_lab_file(lab).backend  # virtual on hardware: read_swarm refuses
    if args.backend is None and args.backend_required:
        raise OptionError("choose a backend: --backend sim|virtual|real, or --lab FILE")


ROSTER_HELP = "roster TOML: tag id -> robot uid (real; virtual: instead of the lab's)"


def add_swarm_options(
    parser: argparse.ArgumentParser, time_scale_help: str, *, roster_help: str | None = ROSTER_HELP
) -> None:
    """Add how a command reaches its swarm: ``--lab``, ``--port``, ``--camera``,
    ``--calibration``, ``--roster`` (not when ``roster_help`` is None: the command makes its
    own roster), ``--time-scale``; ``swarm_options`` reads them back."""
    parser.add_argument(
        "--lab", type=Path, default=None, help="lab file (from virtual-lab --describe)"
    )
    parser.add_argument("--port", default=None, help="the OHC's serial port (real)")
    parser.add_argument("--camera", default=None, help="camera: device index or URL (real)")
    parser.add_argument(
        "--calibration", type=Path, default=None, help="arena calibration file (real, virtual)"
    )
    if roster_help is not None:
        parser.add_argument("--roster", type=Path, default=None, help=roster_help)
    parser.add_argument("--time-scale", type=time_scale, default=None, help=time_scale_help)


SWARM_OPTIONS = ("lab", "port", "camera", "calibration", "roster", "time_scale", "detector")


def swarm_options(args: argparse.Namespace) -> dict[str, Any]:
    """What the options of ``add_swarm_options`` (and ``--detector``) named, as
    ``station.backend.read_swarm`` takes it (the options a command lacks are left out)."""
    return {name: getattr(args, name) for name in SWARM_OPTIONS if hasattr(args, name)}


def add_detector_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--detector``: which tag detector finds the tags (default auto)."""
    parser.add_argument(
        "--detector",
        choices=DETECTORS,
        default="auto",
        help=(
            "tag detector: aruco (fastest), apriltag3 (finds more small or blurred tags, "
            "slower) or auto (aruco, then AprilTag 3 where an expected tag was not found; "
            "default)"
        ),
    )


@dataclass(frozen=True)
class NumberList:
    """An argparse ``type=``: comma-separated numbers, each checked by ``item``; a tuple."""

    item: Number

    @property
    def __name__(self) -> str:
        return f"comma-separated numbers, each {self.item.describe()}"

    def __call__(self, text: str) -> tuple[int | float, ...]:
        parts = [part.strip() for part in text.split(",")]
        if not all(parts):
            raise argparse.ArgumentTypeError(f"must be {self.__name__}, got {text!r}")
        try:
            return tuple(self.item(part) for part in parts)
        except argparse.ArgumentTypeError:
            raise argparse.ArgumentTypeError(f"must be {self.__name__}, got {text!r}") from None


def build_model(
    model: type[Model],
    values: Mapping[str, Any],
    *,
    options: Mapping[str, str],
    source: str | None = None,
) -> Model:
    """``model`` from ``values``; a refusal is an OptionError naming the option of each field.

    ``options`` maps dotted field paths (``comms.msg_success``) to the option that set them;
    the other fields' problems are named by key, after ``source`` (the file they came from).
    """
    import pydantic

    from ohc_protocol.files import describe_problems

    def option_of(loc: tuple[int | str, ...]) -> str | None:
        for end in range(len(loc), 0, -1):
            option = options.get(".".join(str(part) for part in loc[:end]))
            if option is not None:
                return option
        return None

    try:
        return model.model_validate(dict(values))  # type: ignore[attr-defined]
    except pydantic.ValidationError as error:
        items = error.errors()
        by_option = [item for item in items if option_of(tuple(item["loc"]))]
        by_key = [item for item in items if not option_of(tuple(item["loc"]))]
        parts = (
            [describe_problems(by_option, lambda loc: option_of(loc) or "")] if by_option else []
        )
        if by_key:
            keys = describe_problems(by_key)
            parts.append(f"{source}: {keys}" if source else keys)
        raise OptionError("; ".join(parts)) from None

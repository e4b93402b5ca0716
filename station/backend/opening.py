"""The one way to open a backend: what the user named to reach a swarm, read and checked before
any work (``read_swarm``), then opened (``open_swarm``, or ``open_backend`` by name).

Every command, the panel and the demo open their backend here, so the rules of which option
goes with which backend are written once and every refusal names the option as typed:

- ``sim``: the world the caller describes (``SimWorld``); ``--time-scale`` paces it to the
  clock, ``--tracked`` films and tracks it (a filmed world also takes ``--roster``),
  ``--profiles`` makes its robots a lab's measured ones. No ``--lab``, ``--port``,
  ``--camera`` or ``--calibration``.
- ``virtual``: the real backend on a virtual lab: the lab file ``--lab``, or a lab started
  for the purpose with the caller's lab options (``--time-scale`` its clock); ``--roster``
  instead of the lab's own, ``--calibration``. No ``--port`` or ``--camera``.
- ``real``: an OHC on ``--port`` (default: the one attached) and ``--camera`` with
  ``--roster``, or a lab file saying where they are (``--lab``); ``--calibration``,
  ``--time-scale``.

A lab file names its port, camera and clock: ``--port``, ``--camera`` and ``--time-scale``
cannot be used with it. Every backend that tracks finds tags with ``detector``.
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from station.backend.interface import Backend, BackendError, did_you_mean
from station.backend.names import BACKEND_NAMES, BACKENDS
from vision_tracker.arena import ArenaCalibration
from vision_tracker.roster import Roster

if TYPE_CHECKING:
    import numpy as np

    from sim_backend.programs import ProgramRegistry
    from sim_backend.virtual_lab.labfile import LabFile
    from sim_backend.world.config import WorldConfig

__all__ = [
    "BACKEND_NAMES",
    "SimWorld",
    "SwarmRequest",
    "backend_class",
    "check_backend_name",
    "open_backend",
    "open_swarm",
    "read_swarm",
    "refuse_options",
]


@dataclass(frozen=True)
class SwarmRequest:
    """What the user named to reach a swarm, read and checked by ``read_swarm``.

    ``lab``: a lab file's content; ``roster``: the roster to track by (for ``virtual``,
    instead of the lab's); ``default_roster``: the roster the work itself names (a trial
    spec's robots), the real backend's when no ``roster`` is given; ``time_scale``: lab
    seconds per wall second (None: the backend's own); ``tracked`` and ``profiles``: the
    sim backend's ``--tracked`` and ``--profiles``.
    """

    backend: str
    lab: LabFile | None = None
    port: str | None = None
    camera: str | None = None
    calibration: ArenaCalibration | None = None
    roster: Roster | None = None
    default_roster: Roster | None = None
    time_scale: float | None = None
    detector: str = "auto"
    tracked: bool = False
    profiles: Path | None = None

    @property
    def has_port(self) -> bool:
        """Whether the backend talks to an OHC on a serial port (the simulator does not)."""
        return self.backend != "sim"

    @property
    def starts_lab(self) -> bool:
        """Whether opening starts a virtual lab for the purpose (virtual, no lab file)."""
        return self.backend == "virtual" and self.lab is None

    @property
    def makes_swarm(self) -> bool:
        """Whether the station makes the swarm itself (a simulated world, or a lab started for
        the purpose), so it knows the robots' tags and the arena."""
        return self.backend == "sim" or self.starts_lab

    def describe(self, world: SimWorld | None = None) -> str:
        """One line saying which swarm this is (the panel shows it)."""
        if self.backend == "sim":
            robots = (world or SimWorld()).robots
            return f"sim: {robots} simulated robots"
        if self.backend == "virtual":
            return (
                "virtual: a lab started for it"
                if self.lab is None
                else f"virtual lab on {self.lab.port}"
            )
        camera = self.camera if self.lab is None else self.lab.camera
        return f"real: camera {camera}"

    @property
    def port_named(self) -> str | None:
        """The OHC's port the user or the lab file named (None: none, or the one attached)."""
        return self.lab.port if self.lab is not None else self.port


@dataclass(frozen=True)
class SimWorld:
    """The simulated swarm a caller describes for the sim backend (ignored by the others).

    ``world``: a ``WorldConfig`` (None: the default); ``uids``, explicit ``poses`` (robots,
    3: x_mm, y_mm, theta_rad), every program's ``controller_options``; ``tracked``: the work
    needs the camera and the tracker; ``paced``: always paced to the clock (a person
    watches); ``physical``: the virtual lab's physical robots; ``tags`` on the robots;
    ``camera_fps`` (None: the backend's default).
    """

    world: WorldConfig | None = None
    uids: Sequence[int] | None = None
    poses: np.ndarray | None = None
    controller_options: Mapping[str, Any] | None = None
    tracked: bool = False
    paced: bool = False
    physical: bool = False
    tags: Sequence[int] | None = None
    camera_fps: float | None = None

    @property
    def robots(self) -> int:
        """How many robots the world holds."""
        if self.uids is not None:
            return len(self.uids)
        if self.world is not None:
            return self.world.robots
        from sim_backend.world.config import WorldConfig

        return WorldConfig().robots


def read_swarm(
    backend: str,
    *,
    lab: str | Path | LabFile | None = None,
    port: str | None = None,
    camera: str | None = None,
    calibration: str | Path | ArenaCalibration | None = None,
    roster: str | Path | Roster | None = None,
    default_roster: str | Path | Roster | None = None,
    time_scale: float | None = None,
    detector: str = "auto",
    tracked: bool = False,
    profiles: str | Path | None = None,
    roster_option: str = "--roster",
) -> SwarmRequest:
    """The swarm ``backend`` with what the user named, checked (an option that does not apply
    is refused by name, one the backend needs is asked for) and then read (each file's fault
    one error naming it), before any work. Files may be paths or already read;
    ``roster_option`` names what gives the real backend its roster in the refusal."""
    check_backend_name(backend)
    if backend == "sim":
        refuse_options(
            "the sim backend", lab=lab, port=port, camera=camera, calibration=calibration
        )
    else:
        if tracked:
            raise BackendError(
                f"--tracked is for the sim backend; the {backend} backend always tracks"
            )
        if profiles is not None:
            raise BackendError(f"--profiles is for the sim backend, not the {backend} backend")
    if backend == "virtual":
        refuse_options("the virtual backend", port=port, camera=camera)
    if lab is not None:
        refuse_options(
            "--lab (the lab file names the port, the camera and the clock)",
            port=port,
            camera=camera,
            time_scale=time_scale,
        )
    elif backend == "real":
        if camera is None:
            raise BackendError("the real backend needs --camera (or --lab)")
        if roster is None and default_roster is None:
            raise BackendError(f"the real backend needs {roster_option} (or --lab)")
    lab = _lab_file(lab)
    if backend == "virtual" and lab is not None and lab.hardware:
        raise BackendError(
            "--backend virtual contradicts --lab, a lab file of hardware: leave --backend out"
        )
    return SwarmRequest(
        backend=backend,
        lab=lab,
        port=port,
        camera=camera,
        calibration=_calibration(calibration),
        roster=_roster(roster),
        default_roster=_roster(default_roster),
        time_scale=time_scale,
        detector=detector,
        tracked=tracked,
        profiles=None if profiles is None else Path(profiles),
    )


def open_swarm(
    swarm: SwarmRequest,
    *,
    world: SimWorld | None = None,
    lab_options: Mapping[str, Any] | None = None,
    registry: ProgramRegistry | None = None,
    notify: Callable[[str], None] | None = None,
    **options: Any,
) -> Backend:
    """The backend ``swarm`` names, opened: the sim backend on ``world``; the virtual backend
    on its lab file, or on a lab started with ``lab_options``; the real backend. ``options``:
    more of the backend's own (``upload_config``, a ``port`` chosen since), over these."""
    common: dict[str, Any] = {"registry": registry, "notify": notify, "detector": swarm.detector}
    if swarm.backend == "sim":
        made = _sim_options(swarm, world or SimWorld())
    elif swarm.backend == "virtual":
        made = _virtual_options(swarm, lab_options)
    else:
        made = _real_options(swarm)
    return open_backend(swarm.backend, **{**common, **made, **options})


def open_backend(name: str, **options: Any) -> Backend:
    """Open the backend ``name`` with its own options (each backend refuses unknown ones)."""
    cls = backend_class(name)
    try:
        inspect.signature(cls).bind(**options)
    except TypeError as error:
        raise BackendError(f"{name} backend: {error}") from None
    return cls(**options)


def check_backend_name(name: str) -> None:
    """Refuse a backend name that is not registered, saying which was meant."""
    if name not in BACKENDS:
        raise BackendError(f"unknown backend {name!r}{did_you_mean(name, BACKENDS)}")


def backend_class(name: str) -> type[Backend]:
    """The backend class registered as ``name`` (imported on first use)."""
    check_backend_name(name)
    module_name, class_name = BACKENDS[name].split(":")
    return getattr(importlib.import_module(module_name), class_name)


def refuse_options(where: str, **given: Any) -> None:
    """Refuse options that do not apply, naming them as the user typed them."""
    wrong = [f"--{key.replace('_', '-')}" for key, value in given.items() if value is not None]
    if wrong:
        raise BackendError(f"{', '.join(wrong)} cannot be used with {where}")


# ----- each backend's options ------------------------------------------------------------------
def _sim_options(swarm: SwarmRequest, world: SimWorld) -> dict[str, Any]:
    """SimBackend's options: the world described, paced and filmed as asked."""
    tracked = swarm.tracked or world.tracked
    if swarm.roster is not None and not tracked:
        raise BackendError("--roster cannot be used with the sim backend without --tracked")
    options: dict[str, Any] = {
        "world": world.world,
        "uids": world.uids,
        "poses": world.poses,
        "controller_options": world.controller_options,
        "tracked": tracked,
        "physical": world.physical,
        "tags": world.tags,
        "roster": swarm.roster,
        "paced": world.paced or swarm.time_scale is not None,
        "time_scale": swarm.time_scale or 1.0,
        "profiles": swarm.profiles,
    }
    if world.camera_fps is not None:
        options["camera_fps"] = world.camera_fps
    return options


def _virtual_options(swarm: SwarmRequest, lab_options: Mapping[str, Any] | None) -> dict:
    """VirtualBackend's options: the lab file, or a lab to start (on the clock asked for)."""
    options: dict[str, Any] = {"calibration": swarm.calibration}
    if swarm.roster is not None:
        options["roster"] = swarm.roster
    if swarm.lab is not None:
        return {**options, "lab": swarm.lab}
    lab = dict(lab_options or {})
    if swarm.time_scale is not None:
        lab["time_scale"] = swarm.time_scale
    return {**options, "lab_options": lab}


def _real_options(swarm: SwarmRequest) -> dict[str, Any]:
    """RealBackend's options: the port and camera named, or the lab file's link."""
    roster = swarm.roster or swarm.default_roster
    options: dict[str, Any] = {"calibration": swarm.calibration}
    if swarm.lab is not None:
        from station.backend.real import lab_connection

        options.update(lab_connection(swarm.lab))
        if roster is not None:
            options["roster"] = roster
        return options
    if roster is None:
        raise BackendError("the real backend needs --roster (or --lab)")
    return {
        **options,
        "port": swarm.port,
        "camera": swarm.camera,
        "roster": roster,
        "time_scale": swarm.time_scale or 1.0,
    }


# ----- reading what was named --------------------------------------------------------------------
def _lab_file(lab: str | Path | LabFile | None) -> LabFile | None:
    if lab is None or not isinstance(lab, str | Path):
        return lab
    from sim_backend.virtual_lab.labfile import load_lab_file

    return load_lab_file(lab)


def _calibration(calibration: str | Path | ArenaCalibration | None) -> ArenaCalibration | None:
    if isinstance(calibration, str | Path):
        return ArenaCalibration.load(calibration)
    return calibration


def _roster(roster: str | Path | Roster | None) -> Roster | None:
    return Roster.load(roster) if isinstance(roster, str | Path) else roster

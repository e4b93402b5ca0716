"""Opening the backend a trial runs on, from its spec and what the user typed.

``sim``: the spec makes the world (robots, arena, field, placement, disturbances, seed) on top
of an optional base world configuration. ``virtual``: a lab file, or a lab started for the
trial with the spec's robots, arena, field, placement and seed. ``real``: a port and a camera
with a roster and an arena calibration, or a lab file saying where they are.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sim_backend.programs import ProgramRegistry
from sim_backend.world.config import WorldConfig
from station.backend import Backend, BackendError, backend_class
from station.procedures.trials.spec import TrialSpec
from vision_tracker.arena import ArenaCalibration
from vision_tracker.roster import Roster


def sim_world_config(spec: TrialSpec, base: WorldConfig | None = None) -> WorldConfig:
    """The simulated world of ``spec``: robots, arena, field, placement, disturbances, seed."""
    data = (base or WorldConfig()).model_dump()
    count = spec.robot_count
    if count is None and spec.robots.roster is not None:
        count = len(Roster.load(spec.robots.roster))
    if count is not None:
        data["robots"] = count
    data["seed"] = spec.seed
    data["arena"] = spec.arena.model_dump()
    placement = spec.placement
    if placement.kind != "explicit":
        data["formation"] = {
            **data["formation"],  # a kilombo.json's placement (Kilombo's) and random box stay
            "kind": placement.kind,
            "spacing_mm": placement.spacing_mm,
            "radius_mm": placement.radius_mm,
        }
    light = data["light"]
    light.update(
        field=spec.field.kind, image_path=spec.field.image, image_scale=spec.field.image_scale
    )
    light["noise_sd"] = spec.sim.light_noise_sd
    data["comms"].update(
        distance_noise_mm=spec.sim.distance_noise_mm, msg_success=spec.sim.msg_success
    )
    data["motion"]["preset"] = spec.sim.motion_preset
    return WorldConfig.model_validate(data)


def spec_uids(spec: TrialSpec) -> list[int] | None:
    """The uids the spec names (its list, or its roster file's), or None for a count."""
    if spec.robots.uids is not None:
        return list(spec.robots.uids)
    if spec.robots.roster is not None:
        return [int(u) for u in Roster.load(spec.robots.roster).uids]
    return None


def explicit_poses(spec: TrialSpec) -> np.ndarray | None:
    """Explicit start poses (robots, 3: x_mm, y_mm, theta_rad), or None."""
    if spec.placement.poses is None:
        return None
    poses = np.array(spec.placement.poses, dtype=float)
    poses[:, 2] = np.deg2rad(poses[:, 2])
    return poses


@dataclass(frozen=True)
class Connection:
    """What the user named to reach a lab, read and checked: a lab file, an arena calibration,
    a roster (each None when not given)."""

    lab: Any = None  # sim_backend.virtual_lab.labfile.LabFile
    calibration: ArenaCalibration | None = None
    roster: Roster | None = None


def read_connection(
    lab: str | Path | None, calibration: str | Path | None, roster: str | Path | None
) -> Connection:
    """Read the files the user named (each fault one error naming its file), before any work."""
    lab_file = None
    if lab is not None:
        from sim_backend.virtual_lab.labfile import load_lab_file

        lab_file = load_lab_file(lab)
    return Connection(
        lab=lab_file,
        calibration=None if calibration is None else ArenaCalibration.load(calibration),
        roster=None if roster is None else Roster.load(roster),
    )


def open_trial_backend(
    name: str,
    spec: TrialSpec,
    *,
    registry: ProgramRegistry,
    program_paths: tuple[str, ...] = (),
    connection: Connection = Connection(),
    port: str | None = None,
    camera: str | None = None,
    time_scale: float | None = None,
    tracked: bool = False,
    base_world: WorldConfig | None = None,
    profiles: str | Path | None = None,
    notify: Callable[[str], None] | None = None,
    detector: str = "auto",
) -> Backend:
    """The backend ``name`` opened for ``spec`` with the connection the user gave; every
    backend that tracks finds tags with ``detector`` (aruco, apriltag3 or auto), and the sim
    backend's robots are a lab's measured ones with ``profiles`` (a lab folder)."""
    cls = backend_class(name)
    common: dict[str, Any] = {"registry": registry, "notify": notify, "detector": detector}
    lab, calibration, roster = connection.lab, connection.calibration, connection.roster
    if name == "sim":
        refuse_options(
            "the sim backend",
            lab=lab,
            port=port,
            camera=camera,
            calibration=calibration,
            roster=roster,
        )
        return cls(
            sim_world_config(spec, base_world),
            uids=spec_uids(spec),
            poses=explicit_poses(spec),
            controller_options=spec.sim.controller,
            tracked=tracked,
            paced=time_scale is not None,
            time_scale=time_scale or 1.0,
            profiles=profiles,
            **common,
        )
    if profiles is not None:
        raise BackendError(f"--profiles is for the sim backend, not the {name} backend")
    if tracked:
        raise BackendError(f"--tracked is for the sim backend; the {name} backend always tracks")
    if roster is None and spec.robots.roster is not None:
        roster = Roster.load(spec.robots.roster)
    if name == "virtual":
        refuse_options("the virtual backend", port=port, camera=camera)
        if lab is not None:
            refuse_options("a lab file", time_scale=time_scale)
            return cls(lab, calibration=calibration, **common)
        return cls(lab_options=lab_options(spec, time_scale or 1.0, program_paths), **common)
    if lab is not None:
        refuse_options("--lab", port=port, camera=camera)
        from sim_backend.virtual_lab.labfile import load_lab_file
        from station.backend.real import lab_connection

        connection = lab_connection(load_lab_file(lab))
        if roster is not None:
            connection["roster"] = roster
        if time_scale is not None:
            connection["time_scale"] = time_scale
        return cls(**connection, calibration=calibration, **common)
    if camera is None:
        raise BackendError("the real backend needs --camera (or --lab)")
    if roster is None:
        raise BackendError("the real backend needs --roster, a roster in the spec, or --lab")
    return cls(
        port, camera, calibration=calibration, roster=roster, time_scale=time_scale or 1.0, **common
    )


def lab_options(spec: TrialSpec, time_scale: float, program_paths: tuple[str, ...]) -> dict:
    """A virtual lab for the trial: the spec's robots, arena, field, placement and seed."""
    world = sim_world_config(spec).model_copy(update={"motion": _lab_motion()})
    options: dict[str, Any] = {
        "robots": world.robots,
        "seed": spec.seed,
        "time_scale": time_scale,
        "world": world,
        "programs": tuple(program_paths),
    }
    uids = spec_uids(spec)
    if uids is not None:
        options["uids"] = tuple(uids)
    poses = explicit_poses(spec)
    if poses is not None:
        options["poses"] = tuple(map(tuple, poses.tolist()))
    return options


def _lab_motion():
    """The virtual lab's own motion model (its robots are physical ones)."""
    from sim_backend.virtual_lab.lab import LiveLabConfig

    return LiveLabConfig().world.motion


def refuse_options(where: str, **given: Any) -> None:
    """Refuse options that do not apply, naming them as the user typed them."""
    wrong = [f"--{key.replace('_', '-')}" for key, value in given.items() if value is not None]
    if wrong:
        raise BackendError(f"{', '.join(wrong)} cannot be used with {where}")

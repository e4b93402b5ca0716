"""The swarm a trial runs on, described from its spec for the one opener (station.backend.opening).

The spec makes the simulated world (robots, arena, field, placement, disturbances, seed, on
top of an optional base world configuration) and the virtual lab started for a trial without
a lab file; its roster is the real backend's when the user names none. Which options go with
which backend is the opener's rule, not the trial's.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from sim_backend.programs import ProgramRegistry
from sim_backend.world.config import WorldConfig
from station.backend import Backend, SimWorld, SwarmRequest, open_swarm, read_swarm
from station.procedures.trials.spec import TrialSpec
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
        field=spec.field.kind,
        image_path=spec.field.image,
        image_scale=spec.field.image_scale,
        events=[event.model_dump() for event in spec.field.events],
        rosenbrock=spec.field.rosenbrock.model_dump(),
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


TRIAL_ROSTER = "--roster or a roster in the spec"  # what gives a real trial its roster


def read_trial_swarm(spec: TrialSpec, backend: str, **named: Any) -> SwarmRequest:
    """What the user ``named`` to reach the trial's swarm (``read_swarm``'s options), read and
    checked before any work; the spec's roster is the real backend's when no --roster is
    given."""
    return read_swarm(
        backend, default_roster=spec.robots.roster, roster_option=TRIAL_ROSTER, **named
    )


def open_trial_backend(
    swarm: SwarmRequest,
    spec: TrialSpec,
    *,
    registry: ProgramRegistry,
    program_paths: tuple[str, ...] = (),
    base_world: WorldConfig | None = None,
    notify: Callable[[str], None] | None = None,
) -> Backend:
    """The backend ``swarm`` names, opened for ``spec``: the sim backend on the spec's world
    (on top of ``base_world``), the virtual backend on a lab started with the spec's robots,
    arena, field, placement and seed when no lab file is named."""
    world = SimWorld(
        world=sim_world_config(spec, base_world),
        uids=spec_uids(spec),
        poses=explicit_poses(spec),
        controller_options=spec.sim.controller,
    )
    return open_swarm(
        swarm,
        world=world,
        lab_options=lab_options(spec, program_paths),
        registry=registry,
        notify=notify,
    )


def lab_options(spec: TrialSpec, program_paths: tuple[str, ...] = ()) -> dict:
    """A virtual lab for the trial: the spec's robots, arena, field, placement and seed (its
    clock: the ``--time-scale`` the opener adds)."""
    world = sim_world_config(spec).model_copy(update={"motion": _lab_motion()})
    options: dict[str, Any] = {
        "robots": world.robots,
        "seed": spec.seed,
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

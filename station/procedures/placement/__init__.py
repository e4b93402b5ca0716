"""Placing the swarm: targets from a layout (``layouts``) and the closed loop that drives the
robots there with the placement program and the camera (``drive``)."""

from station.procedures.placement.drive import (
    PlacementOptions,
    PlacementResult,
    RobotPlacement,
    place_robots,
)
from station.procedures.placement.layouts import (
    LAYOUTS,
    Arena,
    Targets,
    check_targets,
    clear_corner_targets,
    layout_targets,
    load_poses,
)

__all__ = [
    "LAYOUTS",
    "Arena",
    "PlacementOptions",
    "PlacementResult",
    "RobotPlacement",
    "Targets",
    "check_targets",
    "clear_corner_targets",
    "layout_targets",
    "load_poses",
    "place_robots",
]

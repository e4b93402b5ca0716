"""What a lab user makes once for a lab: the roster file and the arena calibration (tests)."""

from __future__ import annotations

from pathlib import Path

from sim_backend.virtual_lab.lab import VirtualLab
from station.backend.camera import arena_from_image
from vision_tracker.arena import ArenaLayout
from vision_tracker.roster import Roster, RosterEntry


def roster_and_calibration(lab: VirtualLab, folder: Path) -> tuple[Path, Path]:
    """Write ``folder/roster.toml`` from the lab's description and ``folder/arena.json`` from
    one of its camera frames; return both paths."""
    described = lab.lab_file()
    roster = Roster([RosterEntry(tag=r.tag, uid=r.uid) for r in described.roster])
    roster_path = roster.save(folder / "roster.toml")
    corners = described.arena.corner_tags
    layout = ArenaLayout(
        corner_tags=dict(zip(corners.ids, corners.centres_mm, strict=True)),
        corner_tag_size_mm=corners.size_mm,
    )
    calibration = arena_from_image(
        next(lab.frames()).image,
        layout=layout,
        camera_height_mm=described.camera_height_mm,
        tag_height_mm=described.robot_tag_height_mm,
    )
    return roster_path, calibration.save(folder / "arena.json")

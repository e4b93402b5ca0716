"""Uploads that verify themselves: the camera sees which robots left their bootloader."""

from __future__ import annotations

import numpy as np

from sim_backend.programs import load_registry
from sim_backend.virtual_lab.lab import LiveLabConfig, VirtualLab
from station.backend.real import VirtualBackend


def deafen(lab: VirtualLab, index: int) -> None:
    """Make one robot unable to hear the OHC: its part loss becomes 1 (a hidden truth)."""
    firmware = lab._ohc._firmware
    loss = np.full(lab._ohc.swarm.n, float(firmware.ir_loss))
    loss[index] = 1.0
    firmware.ir_loss = loss


def test_an_upload_at_5_percent_loss_passes_until_every_robot_is_seen_programmed():
    program = load_registry().get("s-cpvm").program
    config = LiveLabConfig(robots=4, time_scale=10, ir_loss=0.05, seed=5)
    with VirtualLab(config) as lab, VirtualBackend(lab.lab_file()) as swarm:
        deafen(lab, 0)
        deaf = int(lab.robots[0].uid)
        result = swarm.upload(program)
        with lab.lock:
            completed = {
                int(r.uid): bool(r.program_pages == program.page_count) for r in lab.robots
            }
    assert result.verified and result.ended_by == "programmed"
    assert result.passes_completed > 3  # the old default of 3 would have left robots behind
    assert result.programmed == {uid: uid != deaf for uid in completed}
    assert result.unprogrammed == (deaf,)
    assert completed == {uid: uid != deaf for uid in completed}  # what the lab says is true

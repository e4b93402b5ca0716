"""Uploads that verify themselves: the camera sees which robots left their bootloader."""

from __future__ import annotations

import numpy as np

from ohc_protocol.upload import UploadConfig, passes_needed
from sim_backend.programs import load_registry
from sim_backend.virtual_lab.lab import LiveLabConfig, VirtualLab
from station.backend.real import RealBackend, VirtualBackend, lab_connection
from vision_tracker.sources import MjpegStreamSource


def deafen(lab: VirtualLab, index: int) -> None:
    """Make one robot unable to hear the OHC: its part loss becomes 1 (a hidden truth)."""
    firmware = lab._ohc._firmware
    loss = np.broadcast_to(np.asarray(firmware.ir_loss, float), (lab._ohc.swarm.n,)).copy()
    loss[index] = 1.0
    firmware.ir_loss = loss


def truth(lab: VirtualLab, program) -> dict[int, bool]:
    """Which robots the lab says hold ``program`` and run it (left the bootloader)."""
    with lab.lock:
        return {
            int(r.uid): bool(r.program_pages == program.page_count and r.state != "BOOTLOADER")
            for r in lab.robots
        }


def test_an_upload_at_5_percent_loss_passes_until_every_robot_is_seen_programmed():
    program = load_registry().get("s-cpvm").program
    config = LiveLabConfig(robots=4, time_scale=10, ir_loss=0.05, seed=5)
    with VirtualLab(config) as lab, VirtualBackend(lab.lab_file()) as swarm:
        deafen(lab, 0)
        deaf = int(lab.robots[0].uid)
        result = swarm.upload(program)
        completed = truth(lab, program)
    assert result.verified and result.ended_by == "programmed"
    assert result.passes_completed > 3  # the old default of 3 would have left robots behind
    assert result.programmed == {uid: uid != deaf for uid in completed}
    assert result.unprogrammed == (deaf,)
    assert completed == {uid: uid != deaf for uid in completed}  # what the lab says is true
    # each robot says why: the deaf one never showed its bootloader, the others left it
    assert "out of the OHC's reach" in result.why[deaf]
    assert all("taking pages" in result.why[u] for u in completed if u != deaf)
    # the part loss was measured from the page flashes of the first pass, and bounds the passes
    assert result.loss_pages >= program.page_count  # a busy camera may miss a page's flash
    assert 0.0 < result.measured_ir_loss < 0.3
    assert result.max_passes == passes_needed(program.page_count, result.measured_ir_loss, robots=4)


def test_with_two_frames_of_three_dropped_no_robot_is_judged_programmed_wrongly():
    """A camera link that loses frames: the judgement waits the window its measured rate
    needs, and a robot still in its bootloader (it heard BOOT, then nothing) is not
    programmed, whatever frames came."""
    program = load_registry().get("s-cpvm").program
    config = LiveLabConfig(robots=3, time_scale=10, ir_loss=0.0, seed=2)
    with VirtualLab(config) as lab:
        stream = MjpegStreamSource(lab.camera_url)
        kept = (frame for index, frame in enumerate(stream) if index % 3 == 0)
        connection = lab_connection(lab.lab_file()) | {"camera": kept}
        upload_config = UploadConfig(packet_gap_s=0.3, bootload_s=1.0)
        stuck = int(lab.robots[2].uid)
        try:
            with RealBackend(**connection, upload_config=upload_config, real_robots=False) as swarm:

                def after_boot(count: int) -> None:
                    deafen(lab, 2)  # it heard BOOT (the first step); no page part reaches it

                result = swarm.upload(program, max_passes=2, progress=after_boot)
                completed = truth(lab, program)
                with lab.lock:
                    stuck_state = lab.robots[2].state
        finally:
            stream.close()
    assert stuck_state == "BOOTLOADER", (stuck_state, result.why)
    assert result.programmed[stuck] is False, result.why
    for uid, ok in result.programmed.items():
        assert ok is not True or completed[uid], (uid, result.why)  # never a false "programmed"
    assert [completed[u] for u in completed if u != stuck] == [True, True], completed
    assert all(result.programmed[u] for u in completed if u != stuck), result.why

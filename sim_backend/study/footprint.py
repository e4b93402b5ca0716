"""The swarm study's memory: the World arrays of each chunk in flight (``World._allocate``'s
shapes, per robot and run) and the rows kept of every run (its robots' and its samples')."""

from __future__ import annotations

from ohc_protocol.messages import DATA_BYTES
from sim_backend.executors.footprint import Footprint
from sim_backend.study.config import StudyConfig
from sim_backend.study.runner import world_config
from sim_backend.world.motion import N_PROFILE
from sim_backend.world.packing import N_SENSE
from sim_backend.world.rules import resolve_rules

# Per robot and run, besides the inbox: pose, cos/sin (5 float64), profile (N_PROFILE float64),
# calibration (4 float64), senses (N_SENSE float64), phase, next slot, uid, cell, order (5 int64), light and inbox count
# (int16), motors, offers, outgoing type, contact flags (6 bytes), the outgoing message.
ROBOT_BYTES = 8 * (5 + N_PROFILE + 4 + N_SENSE + 5) + 2 * 2 + 6 + DATA_BYTES
CONTROLLER_BYTES = 128  # a controller's state per robot and run (PVM holds about 80)
RUN_ROW_BYTES = 16 * 8  # a row of the runs table: 12 columns and the entry's labels
SAMPLE_ROW_BYTES = 11 * 8  # a row of the samples table: 7 columns and the labels


def world_robot_bytes(inbox_size: int) -> int:
    """A robot's arrays in one run of a World: its own, its inbox of ``inbox_size`` messages
    (data, type, int16 distance, int64 CRC) and its controller's state."""
    return ROBOT_BYTES + inbox_size * (DATA_BYTES + 1 + 2 + 8) + CONTROLLER_BYTES


def robot_bytes(study: StudyConfig) -> int:
    """A robot's arrays in one run of the study's world (its rules' inbox)."""
    return world_robot_bytes(resolve_rules(world_config(study, study.conditions[0])).inbox_size)


def study_footprint(study: StudyConfig, workers: int = 1) -> Footprint:
    """``workers`` chunks in flight here; every run's rows kept (the chunks', then the table's)."""
    cells = len(study.entries) * len(study.conditions)
    chunks = cells * -(-study.runs // study.chunk_runs)
    chunk = min(study.chunk_runs, study.runs) * study.robots * robot_bytes(study)
    per_run = study.robots * RUN_ROW_BYTES + study.samples * SAMPLE_ROW_BYTES
    return Footprint(working=min(workers, chunks) * chunk, kept=2 * cells * study.runs * per_run)

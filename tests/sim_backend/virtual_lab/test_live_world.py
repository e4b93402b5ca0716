"""LiveWorld on its own: kilolib states drive a Kilobot world; hidden truths make robots differ."""

import copy

import numpy as np
import pytest

from ohc_protocol.calib import calib_straight, calib_turn_left
from ohc_protocol.messages import Message, MessageType
from sim_backend.controllers.interface import Sensing
from sim_backend.programs import builtin_registry, load_registry
from sim_backend.programs.stand_in import stand_in_hex
from sim_backend.virtual_lab import eeprom as ee
from sim_backend.virtual_lab.live import LiveWorld
from sim_backend.virtual_lab.robot_senses import Senses
from sim_backend.virtual_lab.swarm import Swarm
from sim_backend.virtual_lab.truths import draw_truths
from sim_backend.world.config import WorldConfig
from sim_backend.world.errors import WorldRunError
from sim_backend.world.motion import OFF_L, OFF_R, SLOPE_L, SLOPE_R

from .motors import LEFT, common_value

REGISTRY = builtin_registry()
UIDS = list(range(1, 21))
SPREAD_OUT = WorldConfig(formation={"kind": "grid", "spacing_mm": 120.0})  # no contacts


def command(kind: MessageType) -> bytes:
    return Message.command(kind).to_bytes()


def flash(live: LiveWorld, name: str | None, rows) -> None:
    """Install a registered program's image (or foreign bytes) in some robots."""
    image = REGISTRY.get(name).program.image if name else bytes(range(256)) * 2
    mask = np.zeros(len(UIDS), bool)
    mask[rows] = True
    live.install(image, mask)


def physical(seed: int = 4) -> LiveWorld:
    swarm = Swarm(np.array(UIDS), np.random.default_rng(seed), 8.0)
    truths = draw_truths(swarm.motor_values, seed)
    return LiveWorld(SPREAD_OUT, UIDS, REGISTRY, truths=truths, seed=seed, swarm=swarm)


def plain(seed: int = 4) -> LiveWorld:
    return LiveWorld(WorldConfig(seed=seed), UIDS, REGISTRY, seed=seed)


def displacement(before, after) -> np.ndarray:
    return np.hypot(after[0] - before[0], after[1] - before[1])


def test_ticks_follow_lab_time():
    live = plain()
    assert live.advance_to(1.0) == 31 and live.tick == 31 and live.t_s == 1.0
    assert live.advance_to(0.5) == 0  # never backwards
    live.advance_to(10 / 31)  # k / 31 reaches tick k despite rounding
    live.advance_to(100 / 31)
    assert live.tick == 100


def test_robots_run_the_program_in_their_flash_and_unknown_images_run_nothing():
    live = physical()
    everyone = np.ones(len(UIDS), bool)
    flash(live, "pvm", slice(0, 8))
    flash(live, "cpvm", slice(8, 14))
    flash(live, None, slice(14, 18))  # robots 18, 19 keep an erased flash
    names = live.program_names()
    assert names == ["pvm"] * 8 + ["cpvm"] * 6 + [None] * 6
    assert live.unknown_images().tolist() == [False] * 14 + [True] * 4 + [False] * 2
    start = live.poses()
    live.receive(command(MessageType.RUN), everyone, 0.2)
    live.advance_to(12.0)
    assert (live.swarm.state == 4).all()  # all RUNNING, whatever their flash holds
    moved = displacement(start, live.poses())
    assert (moved[:14] > 0.5).all(), moved  # each moved as its program said
    assert (moved[14:] == 0.0).all()


def test_pause_stops_the_program_and_run_resumes_it_without_setup():
    live = plain()  # no sensor noise: a stepped program would see one reading while paused
    everyone = np.ones(len(UIDS), bool)
    flash(live, "pvm", slice(None))
    live.receive(command(MessageType.RUN), everyone, 0.1)
    live.advance_to(5.0)
    live.receive(command(MessageType.WAKEUP), everyone, 5.0)
    paused = live.poses()
    live.advance_to(25.0)  # 600 ticks: a PVM loop() seeing a constant reading declares success
    assert all(np.array_equal(a, b) for a, b in zip(paused, live.poses(), strict=True))
    done, ticks = live.success()
    assert not done.any() and (ticks == -1).all()
    live.receive(command(MessageType.RUN), everyone, 25.0)
    live.advance_to(30.0)
    assert (live.swarm.setup_runs == 1).all()
    assert (displacement(paused, live.poses()) > 0).any()


def test_reset_and_run_start_the_program_again():
    live = plain()
    everyone = np.ones(len(UIDS), bool)
    flash(live, "cpvm", slice(None))
    live.receive(command(MessageType.RUN), everyone, 0.1)
    live.advance_to(3.0)
    live.receive(command(MessageType.RESET), everyone, 3.0)
    live.receive(command(MessageType.RUN), everyone, 3.5)
    live.advance_to(4.0)
    assert (live.swarm.setups == 2).all() and (live.swarm.setup_runs == 1).all()


def test_a_users_python_program_runs_from_its_program_file(tmp_path):
    (tmp_path / "straight.hex").write_text(stand_in_hex("straight"))
    (tmp_path / "straight.toml").write_text(
        'name = "straight"\nhex = "straight.hex"\n'
        'controller = "tests.sim_backend.virtual_lab.straight:Straight"\n'
    )
    registry = load_registry([tmp_path], environ={})
    live = LiveWorld(SPREAD_OUT, UIDS, registry, seed=1)
    live.install(registry.get("straight").program.image)
    everyone = np.ones(len(UIDS), bool)
    live.receive(command(MessageType.RUN), everyone, 0.1)
    start = live.poses()
    live.advance_to(2.1)
    x, y, _ = live.poses()
    along = (x - start[0]) * np.cos(start[2]) + (y - start[1]) * np.sin(start[2])
    assert live.program_names() == ["straight"] * len(UIDS)
    assert (along > 5.0).all(), along  # the thesis preset drives 7 mm/s
    live.receive(command(MessageType.WAKEUP), everyone, 2.1)
    paused = live.poses()
    live.advance_to(4.0)
    assert all(np.array_equal(a, b) for a, b in zip(paused, live.poses(), strict=True))


def test_calib_turn_left_pivots_every_robot_and_straight_drives_along_the_heading():
    live = physical()
    everyone = np.ones(len(UIDS), bool)
    turn = common_value(live.truths, [LEFT])
    live.receive(calib_turn_left(turn).to_message().to_bytes(), everyone, 0.1)
    start = live.poses()
    live.advance_to(1.1)
    x, y, theta = live.poses()
    turned = np.angle(np.exp(1j * (theta - start[2])))
    assert (turned > 0.1).all(), turned  # counter-clockwise, each at its own rate
    assert np.ptp(turned) > 0.1
    value = common_value(live.truths)
    live.receive(calib_straight(value, value).to_message().to_bytes(), everyone, 1.2)
    start = live.poses()
    live.advance_to(3.2)
    x, y, theta = live.poses()
    along = (x - start[0]) * np.cos(start[2]) + (y - start[1]) * np.sin(start[2])
    across = -(x - start[0]) * np.sin(start[2]) + (y - start[1]) * np.cos(start[2])
    assert (along > 3.0).all(), along
    assert (np.abs(across) < 0.3 * along).all()


def test_truths_differ_robot_to_robot_and_weak_robots_are_slower():
    live = physical()
    truths = live.truths
    assert truths.weak.sum() >= 1
    for name in ("light_gain", "light_offset", "battery_adc"):
        assert np.unique(getattr(truths, name)).size > len(UIDS) // 2, name
    for name in ("reception_mm", "ir_low", "ir_high"):
        assert np.unique(getattr(truths, name), axis=0).shape[0] > len(UIDS) // 2, name
    assert np.array_equal(live.swarm.voltage, truths.battery_adc)
    # Drive every robot at unit effect of both motors (its own values) for 4 s.
    table = truths.motor_table
    left = np.rint(table[:, OFF_L] + table[:, SLOPE_L]).astype(int)
    right = np.rint(table[:, OFF_R] + table[:, SLOPE_R]).astype(int)
    for i in range(len(UIDS)):
        mask = np.arange(len(UIDS)) == i
        message = calib_straight(int(left[i]), int(right[i])).to_message().to_bytes()
        live.receive(message, mask, 0.1)
    start = live.poses()
    live.advance_to(4.1)
    speed = displacement(start, live.poses()) / 4.0
    assert speed[truths.weak].max() < speed[~truths.weak].min()
    assert speed[~truths.weak].min() > 6.0  # mm/s, near the nominal 10 mm/s


def test_ir_reception_falls_off_with_distance_and_readings_follow_each_robots_response():
    truths = draw_truths(np.full((4, 4), 65), seed=2)
    distances = np.array([50, 100, 141, 200], np.int16)  # true distances, one per robot
    k, draws = 8, 2000
    sensing = Sensing(
        light=np.zeros((1, 4), np.int16),
        inbox_count=np.full((1, 4), k, np.int16),
        inbox_data=np.zeros((1, 4, k, 9), np.uint8),
        inbox_type=np.zeros((1, 4, k), np.uint8),
        inbox_distance=np.broadcast_to(distances[None, :, None], (1, 4, k)).copy(),
    )
    senses = Senses(truths, seed=0)
    rows = np.arange(4)
    true_low, true_high = truths.readings(distances, rows)
    tables = (np.tile(np.asarray(true_low, np.int64)[:, None], 14),) * 2  # any tables
    heard = np.zeros(4)
    readings = [[] for _ in range(4)]
    for _ in range(draws):
        result = senses.apply(copy.deepcopy(sensing), *tables)
        heard += result.inbox_count[0]
        for i in range(4):
            m = result.inbox_count[0, i]
            readings[i].extend(
                zip(result.inbox_low_gain[0, i, :m], result.inbox_high_gain[0, i, :m], strict=True)
            )
    rate = heard / (k * draws)
    assert 0.9 < rate[0] < 1.0 and 0.85 < rate[1] < 0.97 and 0.6 < rate[2] < 0.88
    assert rate[3] == 0.0
    for i in range(3):
        low, high = np.mean(readings[i], axis=0) + 0.5  # readings are whole counts
        assert abs(low - true_low[i]) < 0.5 and abs(high - true_high[i]) < 0.5
    assert true_high[0] > true_high[1] > true_high[2]  # both gains fall with distance


def test_distance_estimates_use_the_tables_in_each_robots_eeprom():
    from ohc_protocol.ir_distance import table_distances_mm

    live = physical()
    truths = live.truths
    rows = np.arange(len(UIDS))
    low, high = truths.readings(table_distances_mm()[None, :], rows[:, None])
    ee.write_table(live.swarm.eeprom, ee.IR_LOW, np.round(low))
    ee.write_table(live.swarm.eeprom, ee.IR_HIGH, np.round(high))
    assert not np.array_equal(live.ir_high, np.round(high))  # in EEPROM, not yet in use
    live.receive(command(MessageType.RESET), np.ones(len(UIDS), bool), 0.1)
    flash(live, "pvm", rows)
    live.receive(command(MessageType.RUN), np.ones(len(UIDS), bool), 0.2)
    live.advance_to(0.5)
    assert np.array_equal(live.ir_high, np.round(high))  # the program started with them


def test_a_swarm_with_other_uids_is_refused():
    swarm = Swarm(np.array([5, 6]), np.random.default_rng(0), 8.0)
    with pytest.raises(WorldRunError, match="uids differ"):
        LiveWorld(WorldConfig(), [1, 2], REGISTRY, swarm=swarm)
    with pytest.raises(WorldRunError, match="an image is 1 to 28160 bytes"):
        plain().install(b"")

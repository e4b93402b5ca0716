"""Kilombo's rules, each on its own: pivots, collisions, pushes, slots, distances, time steps."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_backend.controllers.pvm import PVMConfig, PVMController
from sim_backend.world.comms import estimate_distance
from sim_backend.world.config import (
    ArenaConfig,
    CommsConfig,
    ContactConfig,
    WorldConfig,
)
from sim_backend.world.light import LightField
from sim_backend.world.packing import steps_to_reach, tick_of
from sim_backend.world.rules import apply_preset, resolve_rules
from sim_backend.world.world import World
from tests.sim_backend.world.helpers import Scripted

BIG = ArenaConfig(width_mm=2000, height_mm=2000)
TURN_DEG_S = 180.0 * 31 / 256  # the thesis figures: 180 degrees in 256 ticks at e = 1
LEG = math.radians(125.5)


def kilombo(robots=1, **update) -> WorldConfig:
    return apply_preset(WorldConfig(robots=robots, arena=BIG, **update), "kilombo")


def pose_world(config, poses, runs=1):
    return World(config, runs=runs, poses=np.asarray(poses, dtype=float))


class TickLog(Scripted):
    """Scripted motors that also keep the kilo_ticks each loop was given."""

    def __init__(self, motors, transmit=True):
        super().__init__(motors, transmit)
        self.ticks = []

    def step(self, tick, sensing):
        self.ticks.append(tick)
        return super().step(tick, sensing)


def test_the_kilombo_preset_has_kilombo_rules_and_our_presets_keep_ours():
    rules = resolve_rules(kilombo())
    assert (rules.motors, rules.contacts, rules.walls, rules.time_step_s) == (
        "kilombo",
        "kilombo",
        False,
        0.02,
    )
    assert (rules.period_ticks, rules.distance_estimate, rules.delivery) == (
        15,
        "kilombo",
        "kilombo",
    )
    assert (rules.pivot_radius_mm, rules.body_diameter_mm) == (17.0, 34.0)
    ours = resolve_rules(WorldConfig())
    assert (ours.time_step_s, ours.period_ticks, ours.body_diameter_mm, ours.walls) == (
        None,
        16,
        33.0,
        True,
    )
    # one rule switched on its own leaves the others
    walls_only = resolve_rules(WorldConfig(arena=ArenaConfig(walls=False)))
    assert (walls_only.walls, walls_only.contacts, walls_only.time_step_s) == (
        False,
        "station",
        None,
    )


@pytest.mark.parametrize(
    ("motors", "side", "sign"),
    [((75, 0), -1, -1), ((0, 75), +1, +1)],  # left motor: clockwise about the right leg
)
def test_one_pivot_step_moves_the_centre_on_the_17_mm_circle_about_the_turning_sides_leg(
    motors, side, sign
):
    heading = 0.7
    world = pose_world(kilombo(), [[100.0, -50.0, heading]])
    world.attach(Scripted(motors))
    world.step()
    leg = np.array([100.0, -50.0]) + 17.0 * np.array(
        [math.cos(heading + side * LEG), math.sin(heading + side * LEG)]
    )
    centre = np.array([world.x[0, 0], world.y[0, 0]])
    assert np.linalg.norm(centre - leg) == pytest.approx(17.0, abs=1e-9)
    turned = sign * math.radians(TURN_DEG_S) * 0.02
    assert world.th[0, 0] == pytest.approx(heading + turned, abs=1e-12)
    rotate = np.array([[math.cos(turned), -math.sin(turned)], [math.sin(turned), math.cos(turned)]])
    expected = leg + rotate @ (np.array([100.0, -50.0]) - leg)
    assert centre == pytest.approx(expected, abs=1e-9)


def test_both_motors_drive_straight_at_speed_whatever_the_values():
    for values in ((75, 75), (70, 85), (68, 90)):  # effects 1, (0.67, 1.67), (0.53, 2)
        world = pose_world(kilombo(), [[0.0, 0.0, math.pi / 2]])
        world.attach(Scripted(values))
        world.run(31)  # one second: 50 steps
        assert world.steps == 50
        assert (world.x[0, 0], world.y[0, 0]) == pytest.approx((0.0, 7.0), abs=1e-9)


def test_a_motor_outside_the_band_does_not_count():
    world = pose_world(kilombo(), [[0.0, 0.0, 0.0]])
    world.attach(Scripted([67, 75]))  # left effect 0.47: only the right motor counts
    world.step()
    assert world.th[0, 0] == pytest.approx(math.radians(TURN_DEG_S) * 0.02)


def test_a_pair_30_mm_apart_ends_32_mm_apart_after_one_step_without_the_grid():
    """useGrid 0: Kilombo's all-pairs search pushes each touching pair once per step."""
    world = pose_world(kilombo(2, contacts=ContactConfig(pair_pushes=1)), [[0.0, 0.0, 0.0], [60.0, 0.0, 1.0]])  # fmt: skip
    world.attach(Scripted([0, 0]))
    world.x[0, 1] = 30.0  # overlapping bodies (34 mm): Kilombo does not resolve them at once
    world.step()
    assert (world.x[0, 0], world.x[0, 1]) == pytest.approx((-1.0, 31.0))
    world.step()
    assert world.x[0, 1] - world.x[0, 0] == pytest.approx(34.0)  # 1 mm each again: touching


@pytest.mark.parametrize("robots", [2, 70])  # all pairs, and the grid (robots 2.. far off)
def test_under_the_grid_a_touching_pair_is_pushed_apart_twice_per_step(robots):
    """useGrid 1 (Kilombo's default): each robot of a pair finds the other, so a pair still
    touching after its first push is pushed again: 30 mm apart, 34 mm after one step."""
    far = [[-900.0 + 50 * (k % 36), 800.0 + 100 * (k // 36), 0.0] for k in range(robots - 2)]
    for gap, after in ((30.0, 34.0), (33.0, 35.0)):  # 35 mm after one push: no second one
        world = pose_world(kilombo(robots), [[0.0, 0.0, 0.0], [60.0, 0.0, 1.0], *far])
        world.attach(Scripted([0, 0]))
        world.x[0, 1] = gap  # overlapping bodies (34 mm)
        world.step()
        assert world.x[0, 1] - world.x[0, 0] == pytest.approx(after)
        assert world.x[0, 0] + world.x[0, 1] == pytest.approx(gap)  # symmetric pushes


def test_a_still_robot_is_pushed_by_push_displacement():
    config = kilombo(2, contacts=ContactConfig(push_displacement=0.25, pair_pushes=1))
    world = pose_world(config, [[0.0, 0.0, 0.0], [60.0, 0.0, 0.0]])
    # robot 0's motors are on (255: outside the band, so it does not drive); robot 1's are off
    world.attach(Scripted(np.array([[[255, 255], [0, 0]]])))
    world.x[0, 1] = 30.0
    world.step()
    assert world.x[0, 0] == pytest.approx(-1.0)
    assert world.x[0, 1] == pytest.approx(30.25)


def test_no_walls_under_kilombos_rules():
    config = apply_preset(
        WorldConfig(robots=1, arena=ArenaConfig(width_mm=200, height_mm=200)), "kilombo"
    )
    world = pose_world(config, [[0.0, 0.0, 0.0]])
    world.attach(Scripted([75, 75]))
    world.run(31 * 30)
    assert world.x[0, 0] == pytest.approx(210.0)  # 30 s at 7 mm/s, out through the wall


def test_several_loops_see_one_tick_at_the_default_time_step():
    world = pose_world(kilombo(), [[0.0, 0.0, 0.0]])
    log = TickLog([0, 0])
    world.attach(log)
    world.run(62)
    assert world.steps == 100 and world.tick == 62  # 2 s of 0.02 s steps
    assert log.ticks == [math.floor(k * 0.02 * 31 + 1e-9) for k in range(100)]
    assert log.ticks[:8] == [0, 0, 1, 1, 2, 3, 3, 4]
    assert log.ticks[50] == 31  # t = 1 s exactly: 50 x 0.62 is tick 31, not 30
    loops = np.bincount(log.ticks)
    assert set(loops.tolist()) == {1, 2}


def test_a_robot_transmits_once_per_slot_every_15_ticks():
    world = pose_world(kilombo(2), [[0.0, 0.0, 0.0], [50.0, 0.0, 0.0]])
    log = TickLog([0, 0])
    world.attach(log)
    world.run(31 * 10)
    phase = world.phase[0]
    assert phase.max() <= 14
    for receiver, sender in ((0, 1), (1, 0)):
        steps = [k for k, s in enumerate(log.received) if s.inbox_count[0, receiver]]
        assert all(log.received[k].inbox_count[0, receiver] == 1 for k in steps)
        # the slot is tested at the end of the step before (the step whose end sends it)
        sent = [tick_of(k - 1, 0.62, True) for k in steps]
        # from the first slot on (slot 0 too: it is tested after loop 0 set a message)
        assert sent == list(range(phase[sender], 309, 15))


def test_slot_phases_are_uniform_in_0_to_14():
    world = World(kilombo(200, formation={"kind": "grid"}), runs=5)
    counts = np.bincount(world.phase.ravel(), minlength=15)
    assert counts.size == 15 and counts.min() > 0


def test_distance_is_alpha_times_d_minus_34_plus_34():
    config = kilombo(2, comms=CommsConfig(distance_coefficient=0.5))
    world = pose_world(config, [[0.0, 0.0, 0.0], [50.0, 0.0, 0.0]])
    log = TickLog([0, 0])
    world.attach(log)
    world.run(40)
    seen = {
        int(s.inbox_distance[0, i, 0])
        for s in log.received
        for i in range(2)
        if s.inbox_count[0, i]
    }
    assert seen == {42}  # 0.5 x (50 - 34) + 34


def test_distance_noise_floor_and_eight_bits():
    wp = World(kilombo()).wp.copy()
    ip = World(kilombo()).ip.copy()
    rng = np.array([12345], np.uint64)
    from sim_backend.world import packing as pk

    wp[pk.W_DIST_COEFF] = 3.0
    assert estimate_distance(10.0, 0, rng, wp, ip) == 0  # 3 x (10 - 34) + 34 < 0: floored at 0
    wp[pk.W_DIST_COEFF] = 1.0
    assert estimate_distance(300.7, 0, rng, wp, ip) == 300 & 0xFF  # estimate_distance is 8-bit
    wp[pk.W_DIST_NOISE] = 10.0
    draws = np.array([estimate_distance(50.0, 0, rng, wp, ip) for _ in range(4000)])
    assert draws.mean() == pytest.approx(49.5, abs=0.5)  # truncation takes half a mm
    assert draws.std() == pytest.approx(10.0, rel=0.05)
    assert draws.min() >= 0
    near = np.array([estimate_distance(36.0, 0, rng, wp, ip) for _ in range(4000)])
    assert near.min() < 33  # no floor at 33 mm, unlike ours
    ours = World(WorldConfig())
    assert estimate_distance(20.0, 0, rng, ours.wp, ours.ip) >= 33


def test_pvm_counts_loops_so_several_loops_per_tick_succeed_sooner():
    field = LightField(function=lambda x, y: np.full(np.shape(x), 500.0))
    ticks = {}
    for count in ("loops", "ticks"):
        world = World(kilombo(), poses=np.array([[0.0, 0.0, 0.0]]), field=field)
        controller = PVMController(PVMConfig(algorithm="pvm", count=count))
        world.attach(controller)
        world.run(400)
        ticks[count] = int(controller.success()[1][0, 0])
    # the same reading for 300 counts: 300 loops end at step 299, tick floor(299 x 0.62)
    assert ticks == {"loops": 185, "ticks": 299}
    ours = World(WorldConfig(robots=1, arena=BIG), poses=np.array([[0.0, 0.0, 0.0]]), field=field)
    controller = PVMController(PVMConfig(algorithm="pvm"))
    ours.attach(controller)
    ours.run(400)
    assert controller.success()[1][0, 0] == 299  # one loop per tick: the two agree


def test_compiled_and_stepped_kilombo_worlds_agree():
    config = kilombo(30, comms=CommsConfig(msg_success=0.8, distance_noise_mm=10), seed=4)
    fused = World(config, runs=2)
    stepped = World(config, runs=2)
    cf, cs = (PVMController(PVMConfig(algorithm="cs-cpvm")) for _ in range(2))
    fused.attach(cf)
    stepped.attach(cs)
    fused.run(300)
    stepped.run(300, fused=False)
    assert np.array_equal(fused.x, stepped.x) and np.array_equal(fused.th, stepped.th)
    assert np.array_equal(cf.cstate, cs.cstate) and fused.steps == stepped.steps == 484


@settings(max_examples=60, deadline=None)
@given(
    step_s=st.floats(0.001, 1.0),
    start=st.integers(0, 5000),
    ticks=st.integers(0, 3000),
)
def test_a_run_stops_at_the_first_step_whose_tick_reaches_the_target(step_s, start, ticks):
    per_step = step_s * 31
    target = tick_of(start, per_step, True) + ticks
    steps = steps_to_reach(start, target, per_step, True)
    end = start + steps
    assert tick_of(end, per_step, True) >= target
    assert steps == 0 or tick_of(end - 1, per_step, True) < target

"""The Kilobot world: state arrays over (runs, robots), a step function and a multi-tick runner.

``World(config, runs)`` draws every run's poses, motor profiles and message phases from the
run's own generator (seeded by config.seed and the global run index, so chunks of runs are
independent); ``World(config, poses=..., uids=...)`` starts from explicit poses (e.g. the
camera's) with the robots' own kilo_uids.
``attach(controller)`` resets the program; ``step()`` advances one step (every robot's loop
once: one kilo_tick under our rules, ``time_step_s`` under Kilombo's), ``run(ticks)`` until
kilo_ticks has advanced by ``ticks`` (compiled end to end for the built-in controllers and for
C programs, which the world calls once per run per step). ``state()`` is a frozen snapshot.
The rules come from ``sim_backend.world.rules``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ohc_protocol.messages import DATA_BYTES
from sim_backend.controllers.interface import (
    Action,
    Controller,
    CRunner,
    Robots,
    Sensing,
    TickBuffers,
)
from sim_backend.world import engine
from sim_backend.world import packing as pk
from sim_backend.world.actions import check_action, check_ticks
from sim_backend.world.ccall import c_step_runs
from sim_backend.world.comms import MEASURED_RANGE_MM
from sim_backend.world.config import (
    DEFAULT_EVENTS,
    DEFAULT_MOVING,
    TICKS_PER_SECOND,
    LightConfig,
    WorldConfig,
)
from sim_backend.world.errors import WorldRunError
from sim_backend.world.formation import check_poses, initial_poses
from sim_backend.world.grid import ALL_PAIRS_BELOW, GridShape, start_entries
from sim_backend.world.jit import call_with_kernel
from sim_backend.world.light import (
    CALLABLE,
    LightField,
    events_field,
    image_field,
    rosenbrock_field,
)
from sim_backend.world.motion import sample_profiles
from sim_backend.world.obstacles import pack_obstacles
from sim_backend.world.rng import kernel_states, setup_generator
from sim_backend.world.rules import resolve_rules


@dataclass(frozen=True)
class WorldState:
    """A snapshot: poses per run and robot in arena mm, heading in rad CCW from +x, the tick."""

    tick: int
    x_mm: np.ndarray
    y_mm: np.ndarray
    theta_rad: np.ndarray
    light: (
        np.ndarray
    )  # last reading per robot (int16), sensed at the start of the previous tick; -1 before
    state: np.ndarray  # controller's search state per robot (int8)
    motors: np.ndarray  # (runs, robots, 2) uint8

    @property
    def t_s(self) -> float:
        """The snapshot's time in seconds."""
        return self.tick / TICKS_PER_SECOND


def load_light_field(config: WorldConfig, function: Callable | None = None) -> LightField:
    """The configured light field (an image is read with OpenCV as grey scale; moving and
    events fields without events take DEFAULT_MOVING, DEFAULT_EVENTS)."""
    arena = (config.arena.width_mm, config.arena.height_mm)
    if function is not None:
        return LightField(kind="parabolic", function=function, arena_mm=arena)
    if config.light.field == "image":
        import cv2

        if not config.light.image_path:
            raise WorldRunError("light.field = 'image' needs light.image_path")
        image = cv2.imread(str(Path(config.light.image_path)), cv2.IMREAD_GRAYSCALE)
        if image is None:
            raise WorldRunError(
                f"light.image_path: cannot read an image from {config.light.image_path}"
            )
        return image_field(image, arena, config.light.image_scale)
    return light_field_of(config.light, arena)


def light_field_of(light: LightConfig, arena: tuple[float, float]) -> LightField:
    """A built-in field of ``light`` over an arena of ``arena`` mm (not a light map)."""
    if light.field in ("moving", "events"):
        default = DEFAULT_MOVING if light.field == "moving" else DEFAULT_EVENTS
        return events_field(light.events or default, arena, light.field)
    if light.field == "rosenbrock":
        r = light.rosenbrock
        return rosenbrock_field(r.a, r.b, r.unit_mm, r.gain, arena)
    return LightField(kind=light.field, arena_mm=arena)


def _robot_uids(uids: np.ndarray | None, robots: int) -> np.ndarray:
    """The robots' uids as int32 (robots,): 0..robots-1 by default, else distinct 16-bit ones."""
    if uids is None:
        return np.arange(robots, dtype=np.int32)
    array = np.asarray(uids)
    if array.shape != (robots,) or len(np.unique(array)) != robots:
        raise WorldRunError(f"uids: {robots} distinct uids needed, got {array.tolist()}")
    if array.min() < 0 or array.max() > 0xFFFF:
        raise WorldRunError(f"uids: each must be 0..65535, got {array.tolist()}")
    return array.astype(np.int32)


class World:
    """A vectorised Kilobot world of ``runs`` independent runs of ``config.robots`` robots."""

    def __init__(
        self,
        config: WorldConfig,
        runs: int = 1,
        *,
        first_run: int = 0,
        poses: np.ndarray | None = None,
        field: LightField | None = None,
        uids: np.ndarray | None = None,
    ) -> None:
        """``uids``: the robots' kilo_uids (robots,), the same in every run (default 0..n-1)."""
        self.config = config
        n = config.robots
        self.runs, self.robots, self.first_run = runs, n, first_run
        self.field = field if field is not None else load_light_field(config)
        self.rules = resolve_rules(config)
        self.diameter = self.rules.body_diameter_mm
        rngs = [setup_generator(config.seed, first_run + r) for r in range(runs)]
        if poses is None:
            start = np.stack(
                [
                    initial_poses(
                        g,
                        n,
                        config.arena,
                        config.formation,
                        self.diameter,
                        kilombo_seed=config.seed + first_run + r,
                        walls=self.rules.walls,
                    )  # fmt: skip
                    for r, g in enumerate(rngs)
                ]
            )
        else:
            start = np.broadcast_to(np.asarray(poses, dtype=float), (runs, n, 3)).copy()
            for r in range(runs):
                check_poses(start[r], config.arena, self.diameter, "explicit poses")
        self.x = np.ascontiguousarray(start[..., 0])
        self.y = np.ascontiguousarray(start[..., 1])
        self.th = np.ascontiguousarray(start[..., 2])
        self.ct, self.st = np.cos(self.th), np.sin(self.th)
        profiles = sample_profiles(config.motion, rngs, n, self.rules)
        self.profiles = profiles.table
        self.calibration = profiles.calibration
        period = self.rules.period_ticks
        self.phase = np.stack([g.integers(0, period, n) for g in rngs]).astype(np.int64)
        self.next_slot = self.phase.copy()  # each robot's next transmit slot (kilo_ticks)
        self.program_rngs = tuple(rngs)
        self.rng = kernel_states(config.seed, first_run, runs)
        self.uid = np.broadcast_to(_robot_uids(uids, n), (runs, n)).copy()
        self.tick = 0  # kilo_ticks of the next step
        self.steps = 0  # steps run so far (loops of every robot)
        self._allocate(profiles.pivot_radius_mm, profiles.leg_angle_rad)
        self.controller: Controller | None = None
        self.c_runner: CRunner | None = None

    def _allocate(self, pivot_radius: float, leg_angle: float) -> None:
        """Scratch and output arrays, and the packed kernel parameters."""
        c, rules = self.config, self.rules
        runs, n, k = self.runs, self.robots, rules.inbox_size
        radius = MEASURED_RANGE_MM if c.comms.comm_model == "measured" else c.comms.radius_mm
        self.senses = np.zeros((runs, n, pk.N_SENSE))  # each robot's own message model
        self.senses[..., pk.S_LIGHT_NOISE] = c.light.noise_sd
        self.senses[..., pk.S_P_SUCCESS] = c.comms.msg_success
        self.senses[..., pk.S_DIST_NOISE] = c.comms.distance_noise_mm
        self.curves = np.zeros((n, pk.CURVE_ROWS, pk.CURVE_POINTS))
        self.light = np.full((runs, n), -1, np.int16)  # -1: nothing read yet (as kilolib)
        self.inbox_count = np.zeros((runs, n), np.int16)
        self.inbox_data = np.zeros((runs, n, k, DATA_BYTES), np.uint8)
        self.inbox_type = np.zeros((runs, n, k), np.uint8)
        self.inbox_dist = np.zeros((runs, n, k), np.int16)
        self.inbox_crc = np.zeros((runs, n, k), np.int64)
        self.motors = np.zeros((runs, n, 2), np.uint8)
        self.offers = np.zeros((runs, n), np.bool_)
        self.out_msg = np.zeros((runs, n, DATA_BYTES), np.uint8)
        self.out_type = np.zeros((runs, n), np.uint8)
        self.moving = np.zeros((runs, n), np.int8)  # contact flags: bit 0 = moved this tick
        self.disp = np.zeros((runs, n), np.int8)
        obstacles = pack_obstacles(c.arena.obstacles)
        wp = np.zeros(pk.N_WP + obstacles.size)
        wp[pk.N_WP :] = obstacles
        wp[pk.W_HALF_W] = c.arena.width_mm / 2
        wp[pk.W_HALF_H] = c.arena.height_mm / 2
        wp[pk.W_DIAMETER] = self.diameter
        wp[pk.W_PUSH] = c.contacts.push_displacement
        wp[pk.W_RADIUS] = c.comms.radius_mm
        wp[pk.W_P_SUCCESS] = c.comms.msg_success
        wp[pk.W_DIST_NOISE] = c.comms.distance_noise_mm
        wp[pk.W_DIST_COEFF] = c.comms.distance_coefficient
        wp[pk.W_LIGHT_NOISE] = c.light.noise_sd
        wp[pk.W_SENSOR_OFFSET] = c.light.sensor_offset_mm
        wp[pk.W_PIVOT] = pivot_radius
        wp[pk.W_COS_LEG] = np.cos(leg_angle)
        wp[pk.W_SIN_LEG] = np.sin(leg_angle)
        wp[pk.W_TICKS_PER_STEP] = rules.ticks_per_step
        wp[pk.W_REACH] = radius
        ip = np.zeros(pk.N_IP, np.int64)
        ip[pk.I_PERIOD] = rules.period_ticks
        ip[pk.I_PASSES] = c.contacts.iterations
        ip[pk.I_FIELD] = self.field.code
        ip[pk.I_TIMED] = int(rules.time_step_s is not None)
        ip[pk.I_MOTORS] = pk.RULE_CODES[rules.motors]
        ip[pk.I_CONTACTS] = pk.RULE_CODES[rules.contacts]
        ip[pk.I_WALLS] = int(rules.walls)
        ip[pk.I_DISTANCE] = pk.RULE_CODES[rules.distance_estimate]
        ip[pk.I_DELIVERY] = pk.RULE_CODES[rules.delivery]
        ip[pk.I_MEASURED] = int(c.comms.comm_model == "measured")
        ip[pk.I_PAIR_PUSHES] = c.contacts.pair_pushes
        ip[pk.I_OBSTACLES] = len(c.arena.obstacles)
        self.wp, self.ip = wp, ip
        self._layout_grid()
        self.image = np.ascontiguousarray(self.field.image, dtype=float)

    def _layout_grid(self) -> None:
        """The spatial grid's cells, as wide as the farthest any robot hears or touches."""
        c, runs, n = self.config, self.runs, self.robots
        reach = max(float(self.wp[pk.W_REACH]), self.diameter) + 2.0
        shape = GridShape.for_arena(c.arena.width_mm, c.arena.height_mm, reach)
        use_grid = n >= ALL_PAIRS_BELOW
        cells = shape.cols * shape.rows if use_grid else 0
        self.cell_of = np.zeros((runs, n), np.int64)
        self.start = np.zeros((runs, start_entries(cells)), np.int64)
        self.order = np.broadcast_to(np.arange(n, dtype=np.int64), (runs, n)).copy()
        self.wp[pk.W_CELL] = shape.cell_mm
        self.ip[pk.I_USE_GRID] = int(use_grid)
        self.ip[pk.I_COLS] = shape.cols
        self.ip[pk.I_ROWS] = shape.rows

    def hear_by_curves(self, rows: np.ndarray, curves: list[np.ndarray]) -> None:
        """Robots ``rows`` hear by their own measured curves, one (4, points) array each: true
        distance (mm, rising), reception, and the bias and spread (mm) of their estimate;
        nothing is heard past a curve's last point. The curve replaces the world's model
        for them (its share heard and its distance noise). Before the first step (the grid is laid
        anew for the farthest reach)."""
        for row, curve in zip(np.asarray(rows, dtype=np.int64), curves, strict=True):
            curve = np.asarray(curve, float)
            points = curve.shape[1]
            if curve.shape[0] != pk.CURVE_ROWS or not 2 <= points <= pk.CURVE_POINTS:
                raise WorldRunError(
                    f"message curve of robot {row}: ({pk.CURVE_ROWS}, 2..{pk.CURVE_POINTS}) "
                    f"values needed, got {curve.shape}"
                )
            if np.any(np.diff(curve[pk.C_MM]) <= 0):
                raise WorldRunError(f"message curve of robot {row}: distances must rise")
            self.curves[row, :, :points] = curve
            self.curves[row, :, points:] = curve[:, -1:]
            self.senses[:, row, pk.S_CURVE] = points
            self.senses[:, row, pk.S_P_SUCCESS] = 1.0  # the curve is all of what it hears
            self.wp[pk.W_REACH] = max(float(self.wp[pk.W_REACH]), float(curve[pk.C_MM, -1]))
        self._layout_grid()

    def attach(self, controller: Controller) -> None:
        """Reset ``controller`` for these robots; it drives every later tick."""
        controller.reset(
            Robots(
                uid=self.uid.copy(),
                calibration=self.calibration.copy(),
                rngs=self.program_rngs,
                tx_phase=self.phase.copy(),
                tx_period=self.rules.period_ticks,
            )
        )
        runner = controller.c_runner(self.tick_buffers())
        if runner is not None and not self.rules.one_loop_per_tick:
            raise WorldRunError(
                f"controller {controller.name!r}: a C program runs one loop per kilo_tick; "
                f"time_step_s = {self.rules.time_step_s} is "
                f"{self.rules.ticks_per_step:.6g} ticks per step: use a time step of one "
                'tick (1/31 s, or time_step_s = "tick")'
            )
        self.controller = controller
        self.c_runner = runner

    def tick_buffers(self) -> TickBuffers:
        """The world's per-tick arrays, for a C program to read and write in place.

        Under timed steps a message goes out at the end of the step whose tick reaches the
        slot (Kilombo's order), so the program is asked for it after that step's loop: its
        slots are given one tick later (message_tx_success() then runs at the next tick)."""
        timed = self.ip[pk.I_TIMED] != 0
        self._c_phase = self.phase + 1 if timed else self.phase
        return TickBuffers(
            light=self.light,
            inbox_count=self.inbox_count,
            inbox_data=self.inbox_data,
            inbox_type=self.inbox_type,
            inbox_distance=self.inbox_dist,
            inbox_crc=self.inbox_crc,
            motors=self.motors,
            message=self.out_msg,
            message_type=self.out_type,
            transmit=self.offers,
            state=self.disp,
            x_mm=self.x,
            y_mm=self.y,
            cos_theta=self.ct,
            sin_theta=self.st,
            tx_phase=self._c_phase,
            tx_period=self.rules.period_ticks,
            sensor_offset_mm=np.array([self.config.light.sensor_offset_mm], dtype=float),
        )

    def state(self) -> WorldState:
        """A frozen copy of the world's state."""
        return WorldState(
            tick=self.tick,
            x_mm=self.x.copy(),
            y_mm=self.y.copy(),
            theta_rad=self.th.copy(),
            light=self.light.copy(),
            state=self.disp.copy(),
            motors=self.motors.copy(),
        )

    @property
    def t_s(self) -> float:
        """The world's time in seconds: the start of its next step."""
        return self.steps * float(self.wp[pk.W_TICKS_PER_STEP]) / TICKS_PER_SECOND

    def true_light(self) -> np.ndarray:
        """The real-valued field at every robot's centre now (for metrics, not for
        controllers)."""
        return self.field.values(self.x, self.y, self.t_s)

    def _sensor_truth(self) -> np.ndarray:
        """The callable field at the sensors (only evaluated for a Python light field)."""
        if self.field.code != CALLABLE:
            return np.zeros((1, 1))
        off = self.config.light.sensor_offset_mm
        return self.field.values(
            self.x + off * np.cos(self.th), self.y + off * np.sin(self.th), self.t_s
        )

    def step(self) -> None:
        """One step through the controller's Python ``step`` (or its C entry points)."""
        controller = self._require_controller()
        engine.sense_all(
            self.steps, self.x, self.y, self.th, self.ct, self.st, self._sensor_truth(), self.image, self.wp, self.ip,
            self.senses, self.curves, self.rng, self.next_slot, self.offers, self.out_msg, self.out_type, self.light,
            self.inbox_count, self.inbox_data, self.inbox_type, self.inbox_dist, self.inbox_crc,
            self.cell_of, self.start, self.order,
        )  # fmt: skip
        if self.c_runner is not None:
            self._step_c(self.c_runner)
            return
        sensing = Sensing(
            light=self.light.copy(),
            inbox_count=self.inbox_count.copy(),
            inbox_data=self.inbox_data.copy(),
            inbox_type=self.inbox_type.copy(),
            inbox_distance=self.inbox_dist.copy(),
        )
        self._apply(controller.step(self.tick, sensing))
        self._act()
        self._advance(1)

    def _act(self) -> None:
        engine.act_all(
            self.x, self.y, self.th, self.ct, self.st, self.motors, self.profiles, self.wp, self.ip,
            self.moving, self.cell_of, self.start, self.order,
        )  # fmt: skip

    def _advance(self, steps: int) -> None:
        """Count ``steps`` more steps and set the kilo_ticks of the next one."""
        self.steps += steps
        self.tick = self._tick_of(self.steps)

    def _tick_of(self, step: int) -> int:
        """kilo_ticks during ``step`` (as the kernels compute it)."""
        timed = self.ip[pk.I_TIMED] != 0
        return int(pk.tick_of(step, self.wp[pk.W_TICKS_PER_STEP], timed)) if timed else step

    def _step_c(self, runner: CRunner) -> None:
        """The rest of a step for a C program: its step, the motion, its after-motion hook."""
        io = runner.io.ctypes.data
        c_step_runs(runner.step, io, runner.copy_of_run, self.tick)
        self._act()
        c_step_runs(runner.after_motion, io, runner.copy_of_run, self.tick)
        self._advance(1)

    def _apply(self, action: Action) -> None:
        """Copy a controller's outputs into the world, refusing wrong shapes and values."""
        check_action(action, self.controller.name, self.runs, self.robots)
        self.motors[:] = action.motors
        self.out_msg[:] = action.message
        self.out_type[:] = action.message_type
        self.offers[:] = action.transmit
        self.disp[:] = action.state

    def run(self, ticks: int, *, fused: bool = True) -> None:
        """Run every step before kilo_ticks reaches ``tick + ticks`` (a non-negative integer),
        compiled end to end when the controller allows it."""
        ticks = check_ticks(ticks)
        controller = self._require_controller()
        timed = self.ip[pk.I_TIMED] != 0
        steps = pk.steps_to_reach(
            self.steps, self.tick + ticks, float(self.wp[pk.W_TICKS_PER_STEP]), bool(timed)
        )
        if self.c_runner is not None and fused and self.field.code != CALLABLE:
            self._run_c(self.c_runner, steps)
            return
        runner = controller.fused_runner() if fused and self.field.code != CALLABLE else None
        if runner is None:
            for _ in range(steps):
                self.step()
            return
        kernel, cstate, cparams = runner
        call_with_kernel(  # compiled before it runs: a retry runs it once
            engine.run_fused, kernel, self.steps, steps, self.x, self.y, self.th, self.ct, self.st, self.image, self.wp, self.ip,
            self.senses, self.curves, self.rng, self.next_slot, self.offers, self.out_msg, self.out_type, self.light,
            self.inbox_count, self.inbox_data, self.inbox_type, self.inbox_dist, self.inbox_crc,
            self.cell_of, self.start, self.order, self.motors, self.profiles, self.moving,
            self.disp, self.uid, self.calibration, cstate, cparams,
        )  # fmt: skip
        self._advance(steps)

    def _run_c(self, runner: CRunner, steps: int) -> None:
        """``steps`` steps compiled end to end around a C program's entry points."""
        engine.run_fused_c(
            runner.step, runner.after_motion, runner.io.ctypes.data, runner.copy_of_run,
            self.steps, steps, self.x, self.y, self.th, self.ct, self.st, self.image, self.wp, self.ip,
            self.senses, self.curves, self.rng, self.next_slot, self.offers, self.out_msg, self.out_type, self.light,
            self.inbox_count, self.inbox_data, self.inbox_type, self.inbox_dist, self.inbox_crc,
            self.cell_of, self.start, self.order, self.motors, self.profiles, self.moving,
        )  # fmt: skip
        self._advance(steps)

    def _require_controller(self) -> Controller:
        if self.controller is None:
            raise WorldRunError("no controller attached: call World.attach(controller) first")
        return self.controller

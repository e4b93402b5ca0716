"""The thesis's four pseudo-vector-motion controllers (PVM, CPVM, S-CPVM, CS-CPVM) and a
fifth, RW-PVM, the roulette-wheel combination the thesis proposes.

One compiled per-robot kernel implements all five (they share motions, steps, measurement
classes and collision handling and differ in their success rules and in using neighbours'
messages). ``PVMController`` runs it over (runs, robots) arrays behind the controller
interface, and hands the same kernel to the world for compiled multi-tick runs.

Rules, per tick (``tick`` classification, as the published code does):
- the reading L is compared with the last differing reading: lower -> BETTER, higher ->
  WORSE (and L with its tick is remembered); equal -> NONE, or SUCCESS when the success rule
  holds. Option ``classify="step"``: at each decision, compare with the previous decision's
  reading instead.
- a decision every 10 ticks (a turn-around lasts 256): PVM: BETTER -> FORWARD, else turn.
  CPVM family: BETTER -> FORWARD; NONE -> FORWARD three steps running, a turn on the fourth;
  WORSE -> (reverse the turn direction if the previous step was not WORSE and the last
  motion was a turn) then turn around.
- success: PVM the same reading for 300 ticks (it stops while it holds); CPVM the reading
  at its own best for 300 consecutive ticks; S-CPVM at nBest (lowest reading measured or
  received) for 300 consecutive ticks, or within 40 mm of a robot that says it succeeded;
  CS-CPVM as S-CPVM, but from tick 3500 on the ticks at nBest accumulate across visits
  (restarting when nBest changes). CPVM-family successes stop the robot for good.
- RW-PVM: at each decision a roulette wheel (``roulette``) picks the factor that guides
  the step, with probabilities from the weights ``w_momentum``, ``w_cognitive``,
  ``w_social``: momentum keeps the heading (FORWARD); cognition reacts as CPVM does (its
  NONE and WORSE counters advance only on its own steps; WORSE turns around, back towards
  the robot's best); social heads for the neighbour whose message brought the robot's nBest:
  FORWARD while its measured distance shrinks, a turn step when it grew. Social is available
  only while that neighbour was heard within ``social_memory_ticks`` and its reported reading
  is better than the robot's; otherwise its weight goes to the other two in proportion
  (cognition, the robot's own reading against its last, is always available). Success as
  CS-CPVM's.
- collisions: a neighbour's message closer than 40 mm (and not succeeded): the lower uid
  goes forward, the other stops for that tick.
Messages (type NORMAL): reading u16 (low byte first), uid u16, collision-wait, success.
The kernel runs once per loop of the robot's program, with the loop's kilo_ticks: steps end
by kilo_ticks, while the success counters ("300 ticks") advance once per loop, as a counter
in loop() does; under Kilombo's time step (several loops per kilo_tick) they fill sooner in
seconds, as in Kilombo. Option ``count="ticks"`` advances them by the kilo_ticks elapsed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numba
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from ohc_protocol.messages import DATA_BYTES
from sim_backend.controllers.interface import (
    MSG_TYPE_NORMAL,
    Action,
    Controller,
    Robots,
    Sensing,
    robot_seeds,
)
from sim_backend.controllers.roulette import (
    COGNITIVE,
    MOMENTUM,
    SOCIAL,
    integer_weights,
    rand_hard,
    spin,
    split_seeds,
)

ALGORITHMS = ("pvm", "cpvm", "s-cpvm", "cs-cpvm", "rw-pvm")
THESIS_ALGORITHMS = ALGORITHMS[:4]  # the four the thesis studied: the headline study's default
Algorithm = Literal["pvm", "cpvm", "s-cpvm", "cs-cpvm", "rw-pvm"]
PVM, CPVM, SCPVM, CSCPVM, RWPVM = range(5)
STOP, FORWARD, LEFT, RIGHT = range(4)
NONE, BETTER, WORSE, SUCCESS = range(4)
# Search states shown in trajectories and recordings.
SEARCH_FORWARD, SEARCH_TURN, TURN_AROUND, COLLISION_WAIT, SUCCEEDED = range(5)
STATE_NAMES = ("forward", "turn", "turn-around", "collision-wait", "success")
INITIAL_READING = 1023
# RW-PVM's weights (momentum, cognitive, social), from a sweep on the parabolic well.
DEFAULT_WEIGHTS = (1.0, 2.0, 1.0)
NO_UID = -1

# Per-robot state fields (int32).
(
    F_LAST_DIFF, F_LAST_DIFF_TICK, F_BEST, F_NBEST, F_COUNT, F_SUCCESS, F_SUCCESS_TICK,
    F_MOTION, F_STEP_END, F_TURN_DIR, F_NONE_STEPS, F_PREV_WORSE, F_PREV_DECISION,
    F_LAST_READING, F_CLASS, F_TURN_AROUND, F_LAST_TICK,
    F_SOC_UID, F_SOC_READING, F_SOC_DIST, F_SOC_PREV, F_SOC_TICK, F_RNG_LOW, F_RNG_HIGH,
    F_FACTOR, F_CHOSEN_MOMENTUM, F_CHOSEN_COGNITIVE, F_CHOSEN_SOCIAL,
) = range(28)  # fmt: skip
N_FIELDS = 28
FIELD_NAMES = (
    "last_diff", "last_diff_tick", "best", "nbest", "count", "success", "success_tick",
    "motion", "step_end", "turn_dir", "none_steps", "prev_worse", "prev_decision",
    "last_reading", "class", "turn_around", "last_tick",
    "social_uid", "social_reading", "social_distance", "social_previous", "social_tick",
    "rng_low", "rng_high", "factor", "chosen_momentum", "chosen_cognitive", "chosen_social",
)  # fmt: skip
# Parameters (int64).
(
    P_ALGORITHM,
    P_CLASSIFY_STEP,
    P_STEP,
    P_TURN_AROUND,
    P_SUCCESS_TICKS,
    P_CUMULATIVE_FROM,
    P_COLLISION_MM,
    P_UID0_ONLY,
    P_COUNT_TICKS,
    P_W_MOMENTUM,
    P_W_COGNITIVE,
    P_W_SOCIAL,
    P_SOCIAL_MEMORY,
) = range(13)
N_PARAMS = 13


class PVMConfig(BaseModel):
    """A controller of the PVM family and its options (ticks are kilo_ticks)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    algorithm: Algorithm = "s-cpvm"
    classify: Literal["tick", "step"] = "tick"
    step_ticks: int = Field(10, ge=1)
    turn_around_ticks: int = Field(256, ge=1)
    success_ticks: int = Field(300, ge=1)
    cumulative_from_tick: int = Field(3500, ge=0)
    collision_mm: int = Field(40, ge=0)
    initial_turn: Literal["random", "left", "right"] = "random"
    transmitters: Literal["all", "uid0"] = Field(
        "all", description="uid0: the published code's quirk"
    )
    count: Literal["loops", "ticks"] = Field(
        "loops",
        description="success counters advance once per loop (a counter in loop(), as Kilombo "
        "runs it when several loops see one kilo_tick) or by the kilo_ticks elapsed",
    )
    w_momentum: float = Field(
        DEFAULT_WEIGHTS[0], ge=0, description="rw-pvm: the wheel's weight of keeping the heading"
    )
    w_cognitive: float = Field(
        DEFAULT_WEIGHTS[1], ge=0, description="rw-pvm: weight of the own-memory (CPVM) reaction"
    )
    w_social: float = Field(
        DEFAULT_WEIGHTS[2], ge=0, description="rw-pvm: weight of heading for a better neighbour"
    )
    social_memory_ticks: int = Field(
        64, ge=1, description="rw-pvm: a neighbour not heard for longer is no longer followed"
    )

    @model_validator(mode="after")
    def _weights_sum(self) -> PVMConfig:
        if self.w_momentum + self.w_cognitive + self.w_social <= 0:
            raise ValueError("w_momentum + w_cognitive + w_social must be positive")
        return self

    @property
    def weights(self) -> tuple[int, int, int]:
        """RW-PVM's weights as integer shares, as the kernel and the C program hold them."""
        return integer_weights((self.w_momentum, self.w_cognitive, self.w_social))

    def params(self) -> np.ndarray:
        """The kernel's parameter vector."""
        p = np.zeros(N_PARAMS, np.int64)
        p[P_ALGORITHM] = ALGORITHMS.index(self.algorithm)
        p[P_CLASSIFY_STEP] = int(self.classify == "step")
        p[P_STEP] = self.step_ticks
        p[P_TURN_AROUND] = self.turn_around_ticks
        p[P_SUCCESS_TICKS] = self.success_ticks
        p[P_CUMULATIVE_FROM] = self.cumulative_from_tick
        p[P_COLLISION_MM] = self.collision_mm
        p[P_UID0_ONLY] = int(self.transmitters == "uid0")
        p[P_COUNT_TICKS] = int(self.count == "ticks")
        p[P_W_MOMENTUM], p[P_W_COGNITIVE], p[P_W_SOCIAL] = self.weights
        p[P_SOCIAL_MEMORY] = self.social_memory_ticks
        return p


@numba.njit(cache=True, inline="always", error_model="numpy")
def _set_motors(motion, cal, motors, r, i):
    """Motor values of a motion with robot i's calibration values."""
    if motion == FORWARD:
        motors[r, i, 0], motors[r, i, 1] = cal[r, i, 2], cal[r, i, 3]
    elif motion == LEFT:
        motors[r, i, 0], motors[r, i, 1] = cal[r, i, 0], 0
    elif motion == RIGHT:
        motors[r, i, 0], motors[r, i, 1] = 0, cal[r, i, 1]
    else:
        motors[r, i, 0], motors[r, i, 1] = 0, 0


@numba.njit(cache=True, inline="always", error_model="numpy")
def _write_message(msg, r, i, reading, uid, wait, success):
    """The search message: reading and uid (u16, low byte first), collision-wait, success."""
    msg[r, i, 0] = reading & 0xFF
    msg[r, i, 1] = (reading >> 8) & 0xFF
    msg[r, i, 2] = uid & 0xFF
    msg[r, i, 3] = (uid >> 8) & 0xFF
    msg[r, i, 4] = wait
    msg[r, i, 5] = success
    msg[r, i, 6] = 0
    msg[r, i, 7] = 0
    msg[r, i, 8] = 0


@numba.njit(cache=True, inline="always", error_model="numpy")
def _roulette(tick, r, i, reading, state_a, p):
    """RW-PVM: the factor that guides the next step, spun from the robot's rand_hard()
    stream; social is available while the followed neighbour, heard within the memory,
    reported a reading better than this robot's."""
    u = (rand_hard(state_a, r, i, F_RNG_LOW, F_RNG_HIGH) << 8) | rand_hard(
        state_a, r, i, F_RNG_LOW, F_RNG_HIGH
    )
    available = (
        state_a[r, i, F_SOC_UID] != NO_UID
        and tick - state_a[r, i, F_SOC_TICK] <= p[P_SOCIAL_MEMORY]
        and state_a[r, i, F_SOC_READING] < reading
    )
    factor = spin(u, p[P_W_MOMENTUM], p[P_W_COGNITIVE], p[P_W_SOCIAL], available)
    state_a[r, i, F_FACTOR] = factor
    state_a[r, i, F_CHOSEN_MOMENTUM + factor] += 1
    return factor


@numba.njit(cache=True, inline="always", error_model="numpy")
def _towards_neighbour(r, i, state_a):
    """RW-PVM's social step: forward while the followed neighbour's distance shrinks (or is
    not yet known to grow), a turn when it grew; the measurement pair is used once."""
    grew = state_a[r, i, F_SOC_PREV] >= 0 and state_a[r, i, F_SOC_DIST] > state_a[r, i, F_SOC_PREV]
    state_a[r, i, F_SOC_PREV] = state_a[r, i, F_SOC_DIST]
    return state_a[r, i, F_TURN_DIR] if grew else FORWARD


@numba.njit(cache=True, error_model="numpy")
def pvm_kernel(
    tick, r, i, light_a, count_a, data_a, type_a, dist_a, state_a, p, uid_a, cal_a, motors_a, msg_a
):
    """One tick of robot i of run r; returns (transmit, search state, message type)."""
    uid = uid_a[r, i]
    alg = p[P_ALGORITHM]
    social = alg >= SCPVM
    transmit = p[P_UID0_ONLY] == 0 or uid == 0
    if alg != PVM and state_a[r, i, F_SUCCESS] != 0:
        _set_motors(STOP, cal_a, motors_a, r, i)
        _write_message(msg_a, r, i, state_a[r, i, F_LAST_READING], uid, 0, 1)
        return transmit, SUCCEEDED, MSG_TYPE_NORMAL
    reading = np.int32(light_a[r, i])
    limit = p[P_COLLISION_MM]
    nbest_changed = False
    join = False
    yield_stop = False
    go_on = False
    for k in range(count_a[r, i]):
        if type_a[r, i, k] != MSG_TYPE_NORMAL:
            continue
        m_reading = data_a[r, i, k, 0] | (data_a[r, i, k, 1] << 8)
        m_uid = data_a[r, i, k, 2] | (data_a[r, i, k, 3] << 8)
        close = dist_a[r, i, k] < limit
        if social:
            if m_reading < state_a[r, i, F_NBEST]:
                state_a[r, i, F_NBEST] = m_reading
                nbest_changed = True
                if alg == RWPVM:  # follow the neighbour that brought the better reading
                    state_a[r, i, F_SOC_UID] = m_uid
                    state_a[r, i, F_SOC_READING] = m_reading
                    state_a[r, i, F_SOC_DIST] = dist_a[r, i, k]
                    state_a[r, i, F_SOC_PREV] = -1
                    state_a[r, i, F_SOC_TICK] = tick
            elif alg == RWPVM and m_uid == state_a[r, i, F_SOC_UID]:
                state_a[r, i, F_SOC_PREV] = state_a[r, i, F_SOC_DIST]
                state_a[r, i, F_SOC_DIST] = dist_a[r, i, k]
                state_a[r, i, F_SOC_TICK] = tick
            if data_a[r, i, k, 5] != 0 and close:
                join = True
        if close:
            if uid > m_uid:
                yield_stop = True
            elif uid < m_uid:
                go_on = True
    state_a[r, i, F_LAST_READING] = reading
    best_changed = False
    if reading < state_a[r, i, F_BEST]:
        state_a[r, i, F_BEST] = reading
        best_changed = True
    if social and reading < state_a[r, i, F_NBEST]:
        state_a[r, i, F_NBEST] = reading
        nbest_changed = True
    differing = reading != state_a[r, i, F_LAST_DIFF]
    if differing:
        cls = BETTER if reading < state_a[r, i, F_LAST_DIFF] else WORSE
        state_a[r, i, F_LAST_DIFF] = reading
        state_a[r, i, F_LAST_DIFF_TICK] = tick
    else:
        cls = NONE
    elapsed = 1
    if p[P_COUNT_TICKS] != 0:
        elapsed = tick - state_a[r, i, F_LAST_TICK]
        state_a[r, i, F_LAST_TICK] = tick
    if alg == PVM:
        state_a[r, i, F_COUNT] = 1 if differing else state_a[r, i, F_COUNT] + elapsed
    elif alg == CPVM:
        if best_changed:
            state_a[r, i, F_COUNT] = 0
        state_a[r, i, F_COUNT] = (
            state_a[r, i, F_COUNT] + elapsed if reading == state_a[r, i, F_BEST] else 0
        )
    else:
        if nbest_changed:
            state_a[r, i, F_COUNT] = 0
        if reading == state_a[r, i, F_NBEST]:
            state_a[r, i, F_COUNT] += elapsed
        elif alg == SCPVM or tick < p[P_CUMULATIVE_FROM]:
            state_a[r, i, F_COUNT] = 0
    if (not differing and state_a[r, i, F_COUNT] >= p[P_SUCCESS_TICKS]) or join:
        cls = SUCCESS
    state_a[r, i, F_CLASS] = cls
    if cls == SUCCESS:
        if state_a[r, i, F_SUCCESS] == 0:
            state_a[r, i, F_SUCCESS] = 1
            state_a[r, i, F_SUCCESS_TICK] = tick
        state_a[r, i, F_MOTION] = STOP
        _set_motors(STOP, cal_a, motors_a, r, i)
        _write_message(msg_a, r, i, reading, uid, 0, 1)
        return transmit, SUCCEEDED, MSG_TYPE_NORMAL
    if (
        state_a[r, i, F_SUCCESS] != 0
    ):  # a PVM robot whose reading changed leaves success and decides now
        state_a[r, i, F_SUCCESS] = 0
        state_a[r, i, F_SUCCESS_TICK] = -1
        state_a[r, i, F_STEP_END] = tick
    if tick >= state_a[r, i, F_STEP_END]:
        if p[P_CLASSIFY_STEP] != 0:
            prev = state_a[r, i, F_PREV_DECISION]
            dcls = BETTER if reading < prev else (WORSE if reading > prev else NONE)
            state_a[r, i, F_PREV_DECISION] = reading
        else:
            dcls = cls
        last_was_turn = state_a[r, i, F_MOTION] == LEFT or state_a[r, i, F_MOTION] == RIGHT
        length = p[P_STEP]
        factor = COGNITIVE
        if alg == RWPVM:
            factor = _roulette(tick, r, i, reading, state_a, p)
        if alg == PVM:
            motion = FORWARD if dcls == BETTER else state_a[r, i, F_TURN_DIR]
        elif factor == MOMENTUM:
            motion = FORWARD
        elif factor == SOCIAL:
            motion = _towards_neighbour(r, i, state_a)
        elif dcls == BETTER:
            motion = FORWARD
            state_a[r, i, F_NONE_STEPS] = 0
            state_a[r, i, F_PREV_WORSE] = 0
        elif dcls == NONE:
            state_a[r, i, F_NONE_STEPS] += 1
            if state_a[r, i, F_NONE_STEPS] >= 4:
                motion = state_a[r, i, F_TURN_DIR]
                state_a[r, i, F_NONE_STEPS] = 0
            else:
                motion = FORWARD
            state_a[r, i, F_PREV_WORSE] = 0
        else:
            if state_a[r, i, F_PREV_WORSE] == 0 and last_was_turn:
                state_a[r, i, F_TURN_DIR] = RIGHT if state_a[r, i, F_TURN_DIR] == LEFT else LEFT
            motion = state_a[r, i, F_TURN_DIR]
            length = p[P_TURN_AROUND]
            state_a[r, i, F_PREV_WORSE] = 1
            state_a[r, i, F_NONE_STEPS] = 0
        state_a[r, i, F_MOTION] = motion
        state_a[r, i, F_STEP_END] = tick + length
        state_a[r, i, F_TURN_AROUND] = (
            1 if (alg != PVM and factor == COGNITIVE and dcls == WORSE) else 0
        )
    motion = state_a[r, i, F_MOTION]
    wait = 0
    if yield_stop:
        motion = STOP
        wait = 1
    elif go_on:
        motion = FORWARD
    _set_motors(motion, cal_a, motors_a, r, i)
    _write_message(msg_a, r, i, reading, uid, wait, 0)
    if wait:
        state = COLLISION_WAIT
    elif motion == FORWARD:
        state = SEARCH_FORWARD
    elif state_a[r, i, F_TURN_AROUND] != 0:
        state = TURN_AROUND
    else:
        state = SEARCH_TURN
    return transmit, state, MSG_TYPE_NORMAL


@numba.njit(cache=True, error_model="numpy")
def pvm_step_all(
    tick,
    light,
    inbox_count,
    inbox_data,
    inbox_type,
    inbox_dist,
    cstate,
    params,
    uid,
    calibration,
    motors,
    message,
    message_type,
    transmit,
    state,
):
    """pvm_kernel for every robot of every run."""
    runs, n = light.shape
    for r in range(runs):
        for i in range(n):
            tx, s, mt = pvm_kernel(
                tick, r, i, light, inbox_count, inbox_data, inbox_type, inbox_dist, cstate,
                params, uid, calibration, motors, message,
            )  # fmt: skip
            transmit[r, i] = tx
            state[r, i] = s
            message_type[r, i] = mt


def initial_state(robots: Robots, config: PVMConfig) -> np.ndarray:
    """Every robot's starting state (runs, robots, N_FIELDS): readings 1023, first decision now."""
    runs, n = robots.shape
    st = np.zeros((runs, n, N_FIELDS), np.int32)
    st[..., F_LAST_DIFF] = INITIAL_READING
    st[..., F_BEST] = INITIAL_READING
    st[..., F_NBEST] = INITIAL_READING
    st[..., F_PREV_DECISION] = INITIAL_READING
    st[..., F_LAST_READING] = INITIAL_READING
    st[..., F_SUCCESS_TICK] = -1
    st[..., F_LAST_TICK] = -1
    st[..., F_SOC_UID] = NO_UID
    st[..., F_SOC_READING] = INITIAL_READING
    st[..., F_SOC_PREV] = -1
    if config.algorithm == "rw-pvm":  # rand_hard() seeds, drawn first as the C twin's are
        seeds = robot_seeds(robots.rngs, n)[..., 0]
        st[..., F_RNG_LOW], st[..., F_RNG_HIGH] = split_seeds(seeds)
    if config.initial_turn == "random":
        turn = np.array([LEFT if g.random() < 0.5 else RIGHT for g in robots.rngs], np.int32)
    else:
        turn = np.full(runs, LEFT if config.initial_turn == "left" else RIGHT, np.int32)
    st[..., F_TURN_DIR] = turn[:, None]
    return st


@dataclass
class PVMController(Controller):
    """A PVM-family controller over (runs, robots) arrays."""

    config: PVMConfig
    state_names = STATE_NAMES

    def __post_init__(self) -> None:
        self.name = self.config.algorithm
        self.params = self.config.params()
        self.cstate = np.zeros((0, 0, N_FIELDS), np.int32)

    def reset(self, robots: Robots) -> None:
        """Fresh state for every robot; the initial turn direction is drawn per run."""
        self.uid = robots.uid.astype(np.int32)
        self.calibration = robots.calibration.astype(np.uint8)
        self.cstate = initial_state(robots, self.config)

    def step(self, tick: int, sensing: Sensing) -> Action:
        """One tick of every robot."""
        runs, n = sensing.light.shape
        action = Action(
            motors=np.zeros((runs, n, 2), np.uint8),
            message=np.zeros((runs, n, DATA_BYTES), np.uint8),
            message_type=np.zeros((runs, n), np.uint8),
            transmit=np.zeros((runs, n), np.bool_),
            state=np.zeros((runs, n), np.int8),
        )
        pvm_step_all(
            tick, sensing.light, sensing.inbox_count, sensing.inbox_data, sensing.inbox_type,
            sensing.inbox_distance, self.cstate, self.params, self.uid, self.calibration,
            action.motors, action.message, action.message_type, action.transmit, action.state,
        )  # fmt: skip
        return action

    def fused_runner(self):
        """The compiled kernel, its state and parameters, for the world's multi-tick loop."""
        return pvm_kernel, self.cstate, self.params

    def field(self, name: str) -> np.ndarray:
        """One named state field of every robot (a view), e.g. ``field("nbest")``."""
        return self.cstate[..., FIELD_NAMES.index(name)]

    def success(self) -> tuple[np.ndarray, np.ndarray]:
        """Declared success per robot (bool) and the tick it was declared (-1 if none)."""
        return self.cstate[..., F_SUCCESS] != 0, self.cstate[..., F_SUCCESS_TICK].copy()


def pvm_controller(**options) -> PVMController:
    """A PVM-family controller from keyword options (see PVMConfig), as program bundles make it."""
    return PVMController(PVMConfig(**options))

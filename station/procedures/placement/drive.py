"""Driving robots to their targets with the camera in the loop, through the placement program.

ARK's way: the station uploads its placement program (the robots then take addressed moves:
turn left, turn right or straight for a number of ticks), looks at every robot with the
camera, assigns robots to targets (the least total distance, scipy's
``linear_sum_assignment``), then in rounds: every robot not yet within the tolerance (and
the heading tolerance, where a target asks a heading) turns towards its target, looks, goes
straight for the distance left, looks. Robots move a few at once when their paths stay far
apart (collisions), one at a time otherwise. Each robot's turn rate and speed start at the
nominal figures and follow what the camera measured of its last moves. The camera checks
that every move happened: a robot that does not move on its first move (and on the one
retried) is "not responding" (it does not run the placement program, or its motors are dead), one that stops moving later
is "blocked"; one the camera does not see is "not tracked". The swarm is stopped and paused
at the end, and by the backend's safe stop on an error or Ctrl-C.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from scipy.optimize import linear_sum_assignment

from ohc_protocol.kilolib import TICKS_PER_SECOND
from ohc_protocol.placement_program import (
    PLACEMENT_TYPE,
    TICKS_MAX,
    Move,
    PlacementMove,
    stop_every_robot,
)
from ohc_protocol.program import Program
from station.backend import Backend
from station.procedures.calibration.homing import poses_now
from station.procedures.placement.layouts import Arena, Targets, clear_corner_targets
from vision_tracker.tracker import wrap_angle

NO_MOVE_SHARE = 0.1  # a robot that made less than this share of a move did not move
MIN_CHECKED_DEG = 20.0  # turns this large are checked by the camera (smaller ones are noise)
MIN_CHECKED_MM = 20.0  # so are straight moves this long
RATE_RANGE = (0.1, 3.0)  # a measured rate moves the estimate by at most these factors
TURNS = 3  # turns per round at most: a pivot moves the centre, so the aim is looked at again
NEAR_MM = 40.0  # this near, a robot facing away first drives on (a pivot here would
STAGE_MM = 60.0  # push it off its place), this far, before it turns back
BLOCKED_AFTER = 2  # straight moves in a row without progress
SILENT_MOVES = 2  # checked moves of a robot that never moved: it is not responding
DETOUR_MM = 50.0  # a robot this near another's path is driven round (bodies plus margin)
MISSED_ROUNDS = 2  # rounds in a row unseen: the robot is not tracked


class PlacementOptions(BaseModel):
    """How ``place_robots`` drives the swarm."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    tolerance_mm: float = Field(10.0, gt=0, description="a robot this near its target is placed")
    heading_tolerance_deg: float = Field(10.0, gt=0, le=180, description="where a heading is asked")
    max_rounds: int = Field(8, ge=1, le=100, description="rounds of turn-and-go per robot")
    turn_deg_s: float = Field(45.0, gt=0, description="first guess of a robot's pivot rate")
    speed_mm_s: float = Field(10.0, gt=0, description="first guess of a robot's speed")
    apart_mm: float = Field(150.0, ge=0, description="paths of robots moved at once keep apart")
    command_s: float = Field(0.3, gt=0, description="lab s each move is repeated by the OHC")
    settle_s: float = Field(1.0, ge=0, description="lab s after a move before the camera looks")
    watch_s: float = Field(0.5, gt=0, description="lab s between frames watched while moving")
    max_move_s: float = Field(40.0, gt=0, description="the longest single move (lab s)")


@dataclass(frozen=True)
class RobotPlacement:
    """One robot's outcome: its target, where it ended (NaN: not seen), and why if not placed."""

    uid: int
    target_mm: tuple[float, float]
    target_deg: float | None
    x_mm: float
    y_mm: float
    theta_deg: float
    error_mm: float
    moves: int
    placed: bool
    reason: str  # "placed", "no target", "not tracked", "not responding", "blocked", "not reached"


@dataclass(frozen=True)
class PlacementResult:
    """Every robot's outcome, the rounds driven and the lab seconds taken."""

    robots: tuple[RobotPlacement, ...]
    rounds: int
    lab_s: float

    @property
    def all_placed(self) -> bool:
        """Whether every robot is within tolerance."""
        return all(robot.placed for robot in self.robots)

    def table(self) -> str:
        """The per-robot table a user reads."""
        lines = [f"{'uid':>6} {'target_mm':>15} {'at_mm':>15} {'error_mm':>8} {'moves':>5}  result"]
        for r in self.robots:
            target = f"{r.target_mm[0]:.0f},{r.target_mm[1]:.0f}"
            at = "-" if math.isnan(r.x_mm) else f"{r.x_mm:.0f},{r.y_mm:.0f}"
            error = "-" if math.isnan(r.error_mm) else f"{r.error_mm:.1f}"
            lines.append(f"{r.uid:>6} {target:>15} {at:>15} {error:>8} {r.moves:>5}  {r.reason}")
        return "\n".join(lines)


class _Robots:
    """What the loop knows of each robot (arrays over the swarm's uids)."""

    def __init__(self, uids: np.ndarray, options: PlacementOptions) -> None:
        n = uids.size
        self.uids = uids
        self.turn_rate = np.full((n, 2), math.radians(options.turn_deg_s) / TICKS_PER_SECOND)
        self.speed = np.full(n, options.speed_mm_s / TICKS_PER_SECOND)  # mm per tick
        self.responded = np.zeros(n, bool)
        self.stuck = np.zeros(n, np.int64)
        self.silent = np.zeros(n, np.int64)  # checked moves without motion before any motion
        self.missed = np.zeros(n, np.int64)  # rounds in a row the camera did not see it
        self.failed = np.full(n, "", dtype=object)
        self.moves = np.zeros(n, np.int64)
        self.sequence = np.zeros(n, np.int64)

    def next_sequence(self, row: int) -> int:
        self.sequence[row] = (self.sequence[row] + 1) % 256
        return int(self.sequence[row])


def place_robots(
    backend: Backend,
    program: Program,
    targets: Targets | None,
    arena: Arena,
    options: PlacementOptions | None = None,
    notify: Callable[[str], None] | None = None,
) -> PlacementResult:
    """Upload the placement program, drive every robot of ``backend.uids`` to ``targets``
    (None: clear the corner tags) and leave the swarm paused; see the module docstring."""
    o = options or PlacementOptions()
    say = notify or backend.notify
    start = backend.clock.now()
    uids = np.asarray(backend.uids, dtype=np.int64)
    backend.upload(program)
    backend.run()
    robots = _Robots(uids, o)
    x, y, theta = poses_now(backend, uids)
    goal, heading = _assign(targets, uids, np.column_stack([x, y]), arena)
    explicit = targets is not None and targets.uids is not None
    asked = np.isfinite(goal[:, 0]) if explicit else np.ones(uids.size, bool)
    robots.failed[np.isnan(x) & asked] = "not tracked"
    rounds = 0
    try:
        for rounds in range(1, o.max_rounds + 1):
            todo = _todo(robots, goal, heading, x, y, theta, o)
            if not todo.any():
                rounds -= 1
                break
            for batch in _batches(np.flatnonzero(todo), np.column_stack([x, y]), goal, o.apart_mm):
                aim = _aims(batch, np.column_stack([x, y]), goal)
                aim = _staged(batch, np.column_stack([x, y, theta]), aim, goal, arena, o)
                for _ in range(TURNS):
                    pose = _turn(backend, robots, batch, aim, goal, heading, (x, y, theta), o)
                    if pose is None:
                        break
                    x, y, theta = pose
                x, y, theta = _straight(backend, robots, batch, aim, (x, y, theta), o)
            lost = np.isnan(x) & np.isfinite(goal[:, 0]) & (robots.failed == "")
            robots.missed = np.where(lost, robots.missed + 1, 0)
            robots.failed[robots.missed >= MISSED_ROUNDS] = "not tracked"
        x, y, theta = poses_now(backend, uids)
    finally:
        _stop(backend)
    result = _result(robots, goal, heading, (x, y, theta), o, rounds, backend.clock.now() - start)
    for robot in result.robots:
        if robot.reason in ("not responding", "blocked", "not tracked"):
            say(f"place: robot {robot.uid} {robot.reason}")
    return result


def _assign(targets: Targets | None, uids: np.ndarray, xy: np.ndarray, arena: Arena):
    """Each robot's target (robots, 2) and heading (robots,): NaN where it has none; robots
    not seen get no target of a shape layout."""
    n = uids.size
    goal, heading = np.full((n, 2), np.nan), np.full(n, np.nan)
    seen = np.isfinite(xy).all(axis=1)
    if targets is None:
        return clear_corner_targets(xy, arena), heading
    if targets.uids is not None:
        known = {int(u): k for k, u in enumerate(uids)}
        for k, uid in enumerate(targets.uids):
            if uid in known:
                goal[known[uid]], heading[known[uid]] = targets.xy[k], targets.theta_rad[k]
        return goal, heading
    rows = np.flatnonzero(seen)
    if rows.size:
        cost = np.hypot(*(xy[rows, None, :] - targets.xy[None, :, :]).transpose(2, 0, 1))
        robot, target = linear_sum_assignment(cost)
        goal[rows[robot]] = targets.xy[target]
        heading[rows[robot]] = targets.theta_rad[target]
    return goal, heading


def _todo(robots: _Robots, goal, heading, x, y, theta, o: PlacementOptions) -> np.ndarray:
    """Robots still to drive: a target, seen, not given up on, not yet within tolerance."""
    away = np.hypot(goal[:, 0] - x, goal[:, 1] - y)
    off = np.abs(wrap_angle(heading - theta))
    heading_off = np.isfinite(heading) & (off > math.radians(o.heading_tolerance_deg))
    return np.isfinite(away) & (robots.failed == "") & ((away > o.tolerance_mm) | heading_off)


def _batches(rows: np.ndarray, xy: np.ndarray, goal: np.ndarray, apart_mm: float):
    """Groups of robots whose paths (start to target) stay ``apart_mm`` from each other's."""
    order = rows[np.argsort(-np.hypot(*(goal[rows] - xy[rows]).T))]
    left = list(order)
    while left:
        batch = [left.pop(0)]
        for row in list(left):
            if all(_path_gap(xy[row], goal[row], xy[b], goal[b]) >= apart_mm for b in batch):
                batch.append(row)
                left.remove(row)
        yield np.array(batch, dtype=np.int64)


def _path_gap(a0, a1, b0, b1) -> float:
    """The least distance between two paths (segments a0-a1 and b0-b1), sampled."""
    s = np.linspace(0.0, 1.0, 21)[:, None]
    a = a0 + s * (a1 - a0)
    b = b0 + s * (b1 - b0)
    return float(np.hypot(*(a[:, None, :] - b[None, :, :]).transpose(2, 0, 1)).min())


def _aims(batch, xy: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Where each robot drives this round: its target, or a detour beside the nearest robot
    in its way (a body plus margin from its path)."""
    aim = goal.copy()
    for row in batch:
        start, end = xy[row], goal[row]
        path = end - start
        length = float(np.hypot(*path))
        if length < 1e-9:
            continue
        along = ((xy - start) @ path) / length
        side = (xy - start) @ np.array([-path[1], path[0]]) / length
        blocking = (along > 0) & (along < length) & (np.abs(side) < DETOUR_MM)
        blocking[row] = False
        blocking &= np.isfinite(along)
        if blocking.any():
            k = int(np.flatnonzero(blocking)[np.argmin(along[blocking])])
            normal = np.array([-path[1], path[0]]) / length
            away = -1.0 if side[k] > 0 else 1.0
            aim[row] = xy[k] + away * DETOUR_MM * 1.3 * normal
    return aim


def _staged(batch, pose, aim: np.ndarray, goal: np.ndarray, arena: Arena, o: PlacementOptions):
    """Aims with a robot near its target but facing away sent on ahead first, where that
    stays inside the arena and clear of the corner tags."""
    aim = aim.copy()
    for row in batch:
        x, y, theta = pose[row]
        away = math.hypot(goal[row, 0] - x, goal[row, 1] - y)
        facing = math.atan2(goal[row, 1] - y, goal[row, 0] - x)
        if o.tolerance_mm < away < NEAR_MM and abs(
            float(wrap_angle(facing - theta))
        ) > math.radians(45):
            ahead = np.array([[x + STAGE_MM * math.cos(theta), y + STAGE_MM * math.sin(theta)]])
            if arena.inside(ahead)[0] and not arena.near_corner(ahead)[0]:
                aim[row] = ahead[0]
    return aim


def _turn(backend, robots: _Robots, batch, aim, goal, heading, pose, o: PlacementOptions):
    """Turn the robots of ``batch`` to face where they aim (or to the heading asked, once
    at their target); the camera checks the turns and corrects each robot's pivot rate."""
    x, y, theta = pose
    there = np.hypot(goal[batch, 0] - x[batch], goal[batch, 1] - y[batch]) <= o.tolerance_mm
    dx, dy = aim[batch, 0] - x[batch], aim[batch, 1] - y[batch]
    face = np.where(there, heading[batch], np.arctan2(dy, dx))
    angle = wrap_angle(face - theta[batch])
    asked = np.isfinite(angle) & (np.abs(angle) > math.radians(min(8.0, o.heading_tolerance_deg)))
    side = np.where(angle > 0, 0, 1)  # 0: left (counter-clockwise), 1: right
    ticks = np.abs(angle) / robots.turn_rate[batch, side]
    asked &= robots.failed[batch] == ""
    moves = [(r, Move.LEFT if s == 0 else Move.RIGHT, t) for r, s, t, a in zip(batch, side, ticks, asked, strict=True) if a]  # fmt: skip
    if not moves:
        return None
    _send(backend, robots, moves, o)
    x, y, theta = poses_now(backend, robots.uids)
    for (row, move, _), k in zip(moves, np.flatnonzero(asked), strict=True):
        wanted = abs(float(angle[k]))
        if math.degrees(wanted) < MIN_CHECKED_DEG or np.isnan(theta[row]):
            continue
        made = float(wrap_angle(theta[row] - pose[2][row])) * (1 if move == Move.LEFT else -1)
        s = 0 if move == Move.LEFT else 1
        _judge(robots, row, made / wanted, lambda ratio, row=row, s=s: _scale_turn(robots, row, s, ratio), False)  # fmt: skip
    return x, y, theta


def _straight(backend, robots: _Robots, batch, goal, pose, o: PlacementOptions):
    """Drive the robots of ``batch`` straight for the distance left to ``goal`` (their aims)
    along their heading; the camera checks the moves and corrects each robot's speed."""
    x, y, theta = pose
    dx, dy = goal[batch, 0] - x[batch], goal[batch, 1] - y[batch]
    along = dx * np.cos(theta[batch]) + dy * np.sin(theta[batch])
    go = np.isfinite(along) & (np.hypot(dx, dy) > o.tolerance_mm) & (along > o.tolerance_mm / 2)
    go &= robots.failed[batch] == ""
    ticks = along / robots.speed[batch]
    moves = [(r, Move.FORWARD, t) for r, t, g in zip(batch, ticks, go, strict=True) if g]
    if not moves:
        return pose
    sent = _send(backend, robots, moves, o)
    x, y, theta = poses_now(backend, robots.uids)
    for row, t in sent:
        expected = t * robots.speed[row]
        if expected < MIN_CHECKED_MM or np.isnan(x[row]):
            continue
        dx, dy = x[row] - pose[0][row], y[row] - pose[1][row]
        made = dx * math.cos(pose[2][row]) + dy * math.sin(pose[2][row])
        ratio = made / expected

        def scale(r: float, row: int = row) -> None:
            robots.speed[row] *= r

        _judge(robots, row, ratio, scale, True)
    return x, y, theta


def _scale_turn(robots: _Robots, row: int, side: int, ratio: float) -> None:
    robots.turn_rate[row, side] *= ratio


def _judge(robots: _Robots, row: int, ratio: float, scale, straight: bool) -> None:
    """What a move measured says: a robot that never moved is not responding; one that
    moved before and now makes no progress again and again is blocked; otherwise its rate
    follows the measurement."""
    if ratio < NO_MOVE_SHARE:
        if not robots.responded[row]:
            robots.silent[row] += 1  # a second chance: the frames may have come late
            if robots.silent[row] >= SILENT_MOVES:
                robots.failed[row] = "not responding"
        elif straight:
            robots.stuck[row] += 1
            if robots.stuck[row] >= BLOCKED_AFTER:
                robots.failed[row] = "blocked"
        return
    robots.responded[row] = True
    if straight:
        robots.stuck[row] = 0
    scale(float(np.clip(ratio, *RATE_RANGE)))


def _send(backend, robots: _Robots, moves, o: PlacementOptions) -> list[tuple[int, int]]:
    """Send each (row, move, ticks) as an addressed move, then watch until all are done;
    returns the (row, ticks) sent."""
    sent = []
    longest = 0
    limit = min(TICKS_MAX, round(o.max_move_s * TICKS_PER_SECOND))
    for row, move, ticks in moves:
        t = int(np.clip(round(float(ticks)), 1, limit))
        message = PlacementMove(int(robots.uids[row]), robots.next_sequence(row), move, t)
        backend.send_message(PLACEMENT_TYPE, message.to_message().data, o.command_s)
        robots.moves[row] += 1
        sent.append((row, t))
        longest = max(longest, t)
    wait = max(0.0, longest / TICKS_PER_SECOND - (len(moves) - 1) * o.command_s) + o.settle_s
    for _ in backend.observe(wait, every_s=o.watch_s):  # the tracker follows them meanwhile
        pass
    return sent


def _stop(backend: Backend) -> None:
    """Stop every robot's move, then pause the swarm (IDLE, motors off)."""
    backend.send_message(PLACEMENT_TYPE, stop_every_robot(0).to_message().data, 0.3)
    backend.pause()


def _result(robots, goal, heading, pose, o: PlacementOptions, rounds, lab_s) -> PlacementResult:
    """Every robot's outcome once the driving is over."""
    x, y, theta = pose
    within = ~_todo(robots, goal, heading, x, y, theta, o) & np.isfinite(x)
    rows = []
    for k, uid in enumerate(robots.uids):
        error = float(np.hypot(goal[k, 0] - x[k], goal[k, 1] - y[k]))
        lost = np.isnan(x[k]) and np.isfinite(goal[k, 0]) and robots.failed[k] == ""
        if robots.failed[k] == "not tracked" or lost:
            reason = "not tracked"
        elif np.isnan(goal[k, 0]):
            reason = "no target"  # not in the poses file: left where it is
        elif within[k] and robots.failed[k] == "":
            reason = "placed"
        else:
            reason = robots.failed[k] or "not reached"
        rows.append(
            RobotPlacement(
                uid=int(uid),
                target_mm=(float(goal[k, 0]), float(goal[k, 1])),
                target_deg=None if np.isnan(heading[k]) else math.degrees(heading[k]),
                x_mm=float(x[k]),
                y_mm=float(y[k]),
                theta_deg=math.degrees(float(theta[k])),
                error_mm=error,
                moves=int(robots.moves[k]),
                placed=reason in ("placed", "no target"),
                reason=reason,
            )
        )
    return PlacementResult(tuple(rows), rounds, float(lab_s))

"""A scalar reference of the PVM-family rules: one Python object per robot, written from the
spec's text, against which the vectorised controller is checked step by step."""

from __future__ import annotations

from dataclasses import dataclass, field

STOP, FORWARD, LEFT, RIGHT = "stop", "forward", "left", "right"


@dataclass
class ReferenceRobot:
    """One robot running PVM, CPVM, S-CPVM or CS-CPVM."""

    algorithm: str
    uid: int
    calibration: tuple[int, int, int, int]
    turn: str
    classify: str = "tick"
    step_ticks: int = 10
    turn_around_ticks: int = 256
    success_ticks: int = 300
    cumulative_from: int = 3500
    collision_mm: int = 40
    last_diff: int = 1023
    best: int = 1023
    nbest: int = 1023
    prev_decision: int = 1023
    counter: int = 0
    succeeded: bool = False
    success_tick: int = -1
    motion: str = STOP
    next_decision: int = 0
    none_steps: int = 0
    prev_worse: bool = False
    frozen_reading: int = 1023
    turning_around: bool = False
    log: list = field(default_factory=list)

    @property
    def social(self) -> bool:
        return self.algorithm in ("s-cpvm", "cs-cpvm")

    def motors(self, motion: str) -> tuple[int, int]:
        turn_left, turn_right, straight_left, straight_right = self.calibration
        return {
            STOP: (0, 0),
            FORWARD: (straight_left, straight_right),
            LEFT: (turn_left, 0),
            RIGHT: (0, turn_right),
        }[motion]

    def message(self, reading: int, wait: int, success: int) -> list[int]:
        return [reading & 255, reading >> 8, self.uid & 255, self.uid >> 8, wait, success, 0, 0, 0]

    def tick(self, t: int, reading: int, messages: list[tuple[list[int], int, int]]):
        """One tick: returns (motors, message bytes, search-state name)."""
        if self.succeeded and self.algorithm != "pvm":
            return (0, 0), self.message(self.frozen_reading, 0, 1), "success"
        nbest_before, best_before = self.nbest, self.best
        join = stop_here = go_on = False
        for data, msg_type, distance in messages:
            if msg_type != 0:
                continue
            their_reading = data[0] + 256 * data[1]
            their_uid = data[2] + 256 * data[3]
            near = distance < self.collision_mm
            if self.social:
                self.nbest = min(self.nbest, their_reading)
                join = join or (data[5] == 1 and near)
            if near:
                stop_here = stop_here or self.uid > their_uid
                go_on = go_on or self.uid < their_uid
        self.frozen_reading = reading
        self.best = min(self.best, reading)
        if self.social:
            self.nbest = min(self.nbest, reading)
        if reading != self.last_diff:
            klass = "better" if reading < self.last_diff else "worse"
            self.last_diff = reading
        else:
            klass = "none"
        changed_class = klass != "none"
        if self.algorithm == "pvm":
            self.counter = 1 if changed_class else self.counter + 1
        elif self.algorithm == "cpvm":
            if self.best != best_before:
                self.counter = 0
            self.counter = self.counter + 1 if reading == self.best else 0
        else:
            if self.nbest != nbest_before:
                self.counter = 0
            if reading == self.nbest:
                self.counter += 1
            elif self.algorithm == "s-cpvm" or t < self.cumulative_from:
                self.counter = 0
        if (not changed_class and self.counter >= self.success_ticks) or join:
            if not self.succeeded:
                self.succeeded, self.success_tick = True, t
            self.motion = STOP
            return (0, 0), self.message(reading, 0, 1), "success"
        if self.succeeded:  # PVM: the reading moved, success is lost
            self.succeeded, self.success_tick = False, -1
            self.next_decision = t
        if t >= self.next_decision:
            if self.classify == "step":
                decision = (
                    "better"
                    if reading < self.prev_decision
                    else ("worse" if reading > self.prev_decision else "none")
                )
                self.prev_decision = reading
            else:
                decision = klass
            was_turning = self.motion in (LEFT, RIGHT)
            length = self.step_ticks
            if self.algorithm == "pvm":
                self.motion = FORWARD if decision == "better" else self.turn
                self.turning_around = False
            elif decision == "better":
                self.motion, self.none_steps, self.prev_worse = FORWARD, 0, False
                self.turning_around = False
            elif decision == "none":
                self.none_steps += 1
                if self.none_steps == 4:
                    self.motion, self.none_steps = self.turn, 0
                else:
                    self.motion = FORWARD
                self.prev_worse = False
                self.turning_around = False
            else:
                if not self.prev_worse and was_turning:
                    self.turn = RIGHT if self.turn == LEFT else LEFT
                self.motion = self.turn
                length = self.turn_around_ticks
                self.prev_worse, self.none_steps = True, 0
                self.turning_around = True
            self.next_decision = t + length
        motion, wait = self.motion, 0
        if stop_here:
            motion, wait = STOP, 1
        elif go_on:
            motion = FORWARD
        if wait:
            state = "collision-wait"
        elif motion == FORWARD:
            state = "forward"
        elif self.turning_around:
            state = "turn-around"
        else:
            state = "turn"
        return self.motors(motion), self.message(reading, wait, 0), state

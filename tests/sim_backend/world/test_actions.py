"""The world refuses what a user's controller gets wrong, instead of wrapping it into uint8."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_backend.controllers.interface import Action
from sim_backend.controllers.pvm import PVMConfig, PVMController
from sim_backend.world.config import WorldConfig
from sim_backend.world.errors import WorldRunError
from sim_backend.world.world import World
from tests.sim_backend.world.helpers import Scripted


class Returning(Scripted):
    """Scripted robots whose Action has one field replaced by ``value``."""

    name = "user-program"

    def __init__(self, field: str, value) -> None:
        super().__init__([0, 0])
        self.field, self.value = field, value

    def step(self, tick, sensing):
        action = super().step(tick, sensing)
        fields = {name: getattr(action, name) for name in Action.__dataclass_fields__}
        fields[self.field] = np.broadcast_to(self.value, np.shape(fields[self.field])).copy()
        return Action(**fields)


def world_with(controller, robots: int = 3) -> World:
    world = World(WorldConfig(robots=robots, seed=1), runs=2)
    world.attach(controller)
    return world


@pytest.mark.parametrize(
    "field, value",
    [
        ("motors", -1.7),
        ("motors", 256),
        ("motors", 70.5),
        ("motors", np.nan),
        ("motors", -1),
        ("message", 300),
        ("message", -2),
        ("message_type", 256),
        ("transmit", 2),
        ("state", 200),
    ],
)
def test_a_value_out_of_its_field_is_an_error_naming_controller_and_field(field, value):
    world = world_with(Returning(field, value))
    before = world.state()
    with pytest.raises(WorldRunError, match=rf"controller 'user-program': Action\.{field}\[0, 0"):
        world.step()
    assert world.tick == 0 and np.array_equal(world.state().motors, before.motors)


def answering(answer) -> Scripted:
    """A controller whose every step returns ``answer``."""
    controller = Scripted([0, 0])
    controller.step = lambda tick, sensing: answer
    return controller


def test_a_wrong_dtype_or_shape_or_type_is_refused():
    with pytest.raises(WorldRunError, match=r"Action\.motors must hold motor values as numbers"):
        world_with(Returning("motors", "70")).step()
    wrong_shape = Action(
        motors=np.zeros((2, 3, 3), np.uint8),
        message=np.zeros((2, 3, 9), np.uint8),
        message_type=np.zeros((2, 3), np.uint8),
        transmit=np.zeros((2, 3), bool),
        state=np.zeros((2, 3), np.int8),
    )
    with pytest.raises(WorldRunError, match=r"Action\.motors has shape \(2, 3, 3\)"):
        world_with(answering(wrong_shape)).step()
    with pytest.raises(WorldRunError, match="step returned NoneType, not an Action"):
        world_with(answering(None)).step()


@settings(max_examples=30, deadline=None)
@given(left=st.integers(0, 255), right=st.integers(0, 255), as_float=st.booleans())
def test_integer_valued_motors_in_range_are_taken_as_given(left, right, as_float):
    dtype = np.float64 if as_float else np.int64
    world = world_with(Returning("motors", np.array([left, right], dtype)))
    world.step()
    assert (world.motors[..., 0] == left).all() and (world.motors[..., 1] == right).all()


@pytest.mark.parametrize("ticks", [-5, -1, 2.0, 1.5, True, "3", None])
@pytest.mark.parametrize("fused", [True, False])
def test_run_takes_only_a_non_negative_integer_of_ticks(ticks, fused):
    world = world_with(PVMController(PVMConfig(algorithm="cpvm")))
    with pytest.raises(WorldRunError, match=r"World\.run: ticks must be a non-negative integer"):
        world.run(ticks, fused=fused)
    assert world.tick == 0
    world.run(np.int64(3), fused=fused)
    world.run(0, fused=fused)
    assert world.tick == 3

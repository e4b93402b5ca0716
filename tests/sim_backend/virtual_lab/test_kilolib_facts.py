"""The virtual lab, the world and the tracker use kilolib's facts from their one home."""

from ohc_protocol import kilolib
from ohc_protocol.calib import CalibMode
from ohc_protocol.messages import MessageType
from ohc_protocol.packets import PacketType
from sim_backend.virtual_lab import eeprom, messages, states
from sim_backend.world import config as world_config
from vision_tracker import pipeline


def test_every_packet_and_message_type_has_its_virtual_lab_name():
    for kind in PacketType:
        assert getattr(messages, f"PACKET_{kind.name}") == kind
        assert messages.PACKET_NAMES[kind] == kind.name
    for kind in MessageType:
        assert getattr(messages, f"MSG_{kind.name}") == kind
        assert messages.message_name(kind) == kind.name
    for mode in CalibMode:
        assert getattr(messages, f"CALIB_{mode.name}") == mode
    assert messages.message_name(5) == "USER 5"


def test_robot_states_are_kilolibs_plus_the_bootloader():
    for state in kilolib.KiloState:
        assert getattr(states, state.name) == state
        assert states.STATE_NAMES[state] == state.name
    assert states.STATE_NAMES[states.BOOTLOADER] == "BOOTLOADER"
    assert len(set(states.STATE_NAMES)) == len(states.STATE_NAMES)


def test_the_eeprom_map_and_tick_rate_have_one_value():
    assert eeprom.UID == kilolib.EEPROM_UID and eeprom.IR_HIGH == kilolib.EEPROM_IR_HIGH_GAIN
    assert eeprom.MOTOR_ADDRESSES == kilolib.EEPROM_MOTOR_ADDRESSES
    assert world_config.TICKS_PER_SECOND == pipeline.TICKS_PER_SECOND == kilolib.TICKS_PER_SECOND

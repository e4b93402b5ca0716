"""Known answers and properties of the kilolib message CRC."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ohc_protocol.crc import crc16_mcrf4xx, message_crc, message_crc_array

# kilobot-facts.md: CRC of nine zero data bytes then the type.
ZERO_DATA_CRCS = {
    0x00: 0x9C87,  # NORMAL
    0x80: 0x188F,  # BOOT
    0x83: 0x2A14,  # RESET
    0x84: 0x5EAB,  # SLEEP
    0x85: 0x4F22,  # WAKEUP
    0x86: 0x7DB9,  # CHARGE
    0x87: 0x6C30,  # VOLTAGE
    0x88: 0x94C7,  # RUN
    0x89: 0x854E,  # READUID
    0x8A: 0xB7D5,  # CALIB
    0x82: 0x3B9D,  # BOOTPGM_SIZE
}


def test_check_value():
    assert crc16_mcrf4xx(b"123456789") == 0x6F91


@pytest.mark.parametrize(("msg_type", "expected"), sorted(ZERO_DATA_CRCS.items()))
def test_zero_data_vectors(msg_type, expected):
    assert message_crc(bytes(9), msg_type) == expected


def test_vectorised_matches_vectors():
    types = np.array(sorted(ZERO_DATA_CRCS))
    data = np.zeros((len(types), 9), dtype=np.uint8)
    assert message_crc_array(data, types).tolist() == [ZERO_DATA_CRCS[t] for t in types]


@given(st.lists(st.binary(min_size=9, max_size=9), min_size=1, max_size=20), st.integers(0, 255))
def test_vectorised_equals_scalar(messages, msg_type):
    data = np.frombuffer(b"".join(messages), dtype=np.uint8).reshape(-1, 9)
    expected = [message_crc(m, msg_type) for m in messages]
    assert message_crc_array(data, msg_type).tolist() == expected


def test_wrong_length_is_refused():
    with pytest.raises(ValueError, match="9 data bytes"):
        message_crc(bytes(8), 0)

"""Hypothesis strategies for every packet type."""

from hypothesis import strategies as st

from ohc_protocol.gps import GpsEntry
from ohc_protocol.messages import Message
from ohc_protocol.packets import (
    MAX_PAGES,
    PAGE_SIZE,
    BootPage,
    ForwardMsg,
    ForwardMsgSingle,
    ForwardRawMsg,
    GpsFrame,
    LedToggle,
    Stop,
)

messages = st.builds(Message, st.binary(min_size=9, max_size=9), st.integers(0, 255))

gps_entries = st.builds(
    GpsEntry,
    st.integers(0, 0xFFFF),
    st.integers(-0x8000, 0x7FFF),
    st.integers(-0x8000, 0x7FFF),
    st.integers(-0x80, 0x7F),
).filter(lambda entry: not entry.is_terminator)

packets = st.one_of(
    st.just(Stop()),
    st.just(LedToggle()),
    st.builds(ForwardMsg, messages),
    st.builds(ForwardMsgSingle, messages),
    st.builds(ForwardRawMsg, st.binary(min_size=12, max_size=12)),
    st.builds(
        BootPage, st.integers(0, MAX_PAGES - 1), st.binary(min_size=PAGE_SIZE, max_size=PAGE_SIZE)
    ),
    st.builds(GpsFrame, st.lists(gps_entries, max_size=16).map(tuple)),
)

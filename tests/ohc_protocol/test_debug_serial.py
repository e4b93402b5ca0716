"""The debug-serial reader: whole lines, line endings stripped, timestamps from first byte."""

import os
import threading
import time
import tty

from hypothesis import given
from hypothesis import strategies as st

from ohc_protocol.debug_serial import DebugSerialReader, split_lines

# Printable text of a line: any character UTF-8 can carry except the line endings.
TEXT = st.characters(exclude_categories=("Cs",), exclude_characters="\r\n")


@given(st.lists(st.text(alphabet=TEXT, max_size=20), max_size=6))
def test_split_lines_keeps_every_line(texts):
    raw = "".join(text + "\r\n" for text in texts).encode()
    complete, rest = split_lines(raw + b"partial")
    assert [line.decode() for line in complete] == texts and rest == b"partial"


def test_lines_split_across_reads_and_stamped_when_they_began():
    master, slave = os.openpty()
    tty.setraw(slave)
    try:
        with DebugSerialReader(os.ttyname(slave)) as reader:
            os.write(master, b"first ha")
            later = threading.Timer(0.2, os.write, (master, b"lf\nsecond\nunterminated"))
            later.start()
            got = list(reader.lines(duration_s=0.6))
            later.join()
    finally:
        os.close(master)
        os.close(slave)
    assert [line.text for line in got] == ["first half", "second", "unterminated"]
    assert got[0].t_s < 0.15 and got[1].t_s >= 0.15
    assert got[0].unix_s <= got[1].unix_s


def write_at(master: int, data: bytes, when: list[float]) -> None:
    """Write ``data`` to the pty, noting the wall-clock time just before."""
    when.append(time.time())
    os.write(master, data)


def test_a_second_call_stamps_its_lines_when_they_arrived():
    master, slave = os.openpty()
    tty.setraw(slave)
    written: list[float] = []
    try:
        with DebugSerialReader(os.ttyname(slave)) as reader:
            os.write(master, b"one\npartial")
            first = list(reader.lines(duration_s=0.2))
            later = threading.Timer(0.2, write_at, (master, b"two\nthree\n", written))
            later.start()
            second = list(reader.lines(duration_s=0.5))
            later.join()
    finally:
        os.close(master)
        os.close(slave)
    assert [line.text for line in first] == ["one", "partial"]
    assert [line.text for line in second] == ["two", "three"]
    stamps = [line.t_s for line in first + second]
    assert stamps == sorted(stamps) and second[0].t_s > first[-1].t_s
    assert second[0].unix_s >= written[0]


def test_lines_not_taken_wait_for_the_next_call():
    master, slave = os.openpty()
    tty.setraw(slave)
    try:
        with DebugSerialReader(os.ttyname(slave)) as reader:
            os.write(master, b"a\nb\nc\n")
            for line in reader.lines(duration_s=0.3):
                assert line.text == "a"
                break
            rest = [line.text for line in reader.lines(duration_s=0.2)]
    finally:
        os.close(master)
        os.close(slave)
    assert rest == ["b", "c"]

"""The Nab "RTI v1.0" simulator follows its DEVICES.md §1.3 checklist."""

from __future__ import annotations

import pytest
import serial

import simulators  # noqa: F401
from simulators.devices.nab import atoi


@pytest.fixture
def port():
    p = serial.serial_for_url("rtisim://nab?time_scale=0", timeout=2.0)
    lines = [p.readline() for _ in range(15)]
    assert lines[:2] == [b"<UV Turned off.>\r\n", b"<All lights turned on.>\r\n"]
    assert lines[3] == b"RTI-Dome intialized\r\n" and lines[-1] == b"===================\r\n"
    assert p.lit == frozenset(range(64))  # all white on at reset
    return p


def lines(p, n):
    return [p.readline().rstrip(b"\r\n").decode() for _ in range(n)]


def test_atoi():
    assert (atoi("12"), atoi(" 7x"), atoi("junk"), atoi("-3"), atoi("")) == (12, 7, 0, -3, 0)


def test_junk_frame_is_all_off_and_bytes_outside_ignored(port):
    port.write(b"hello 3 <junk>")
    assert lines(port, 2) == ["<UV Turned off.>", "<All lights turned off.>"]
    assert port.lit == frozenset()


def test_single_led_and_unknown_function(port):
    port.write(b"<3,42>")
    assert lines(port, 3)[2] == "<Single LED turned on, number: 42, row: 5, column: 2>"
    assert port.lit == {42}
    port.write(b"<99>")
    assert lines(port, 1) == ["<INCORRECT FUNCTION CALL: 99>"]
    assert port.lit == {42}


def test_long_frame_is_clamped(port):
    port.write(b"<3," + b"0" * 40 + b"7>")  # later bytes overwrite the last of 31 slots
    assert lines(port, 3)[2].startswith("<Single LED turned on, number: 7,")


def test_input_during_a_sequence_waits(port):
    t0 = port.clock.now()
    port.write(b"<5,0><3,1>")  # the second frame queues until the capture has finished
    got = []
    while not got or got[-1] != "<Single LED turned on, number: 1, row: 0, column: 1>":
        got += lines(port, 1)
    assert got.count("<Shutter triggered.>") == 64
    assert "<RTI Capture Completed>" in got
    assert [g for g in got if g.startswith("<Completion")][-1] == "<Completion: 84%>"
    assert port.clock.now() - t0 >= 64 * 0.55
    assert port.lit == {1}

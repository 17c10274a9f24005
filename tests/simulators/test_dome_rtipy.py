"""The RTIPy simulator follows its DEVICES.md §1.4 checklist."""

from __future__ import annotations

import pytest
import serial

import simulators  # noqa: F401


@pytest.fixture
def port():
    p = serial.serial_for_url("rtisim://rtipy?time_scale=0", timeout=3.0)
    p.advance(1.0)  # the reset
    return p


def test_idle_terminated_command_and_reply(port):
    t0 = port.clock.now()
    port.write(b"T,3,0,5")
    reply = port.read(46)
    assert reply == b"I received: T,3,0,5 the instructionByte was: T"
    assert port.clock.now() - t0 >= 1.0  # acts only after 1 s of silence
    assert port.lit == {0}
    port.advance(4.9)
    assert port.lit == {0}
    port.advance(0.2)
    assert port.lit == frozenset()


def test_pieces_within_one_second_are_one_command(port):
    port.write(b"T,4,")
    port.advance(0.5)
    port.write(b"0,1")
    assert port.read(46) == b"I received: T,4,0,1 the instructionByte was: T"
    assert port.lit == {1}


def test_line_ending_changes_the_command(port):
    port.write(b"L\n")
    assert port.read(60).startswith(b"I received: L\n the instructionByte was: L\n")
    assert port.lit == frozenset()  # "L\n" is not "L"


def test_capture_counter_survives_until_reset(port):
    port.write(b"C,10,10,0,1,3,13,5")
    port.read(100)
    port.advance(10.0)
    assert port.sim.firmware.count == 5
    assert [e for e in port.sim.events if e[1] == "shutter"].__len__() == 5
    port.write(b"C,10,10,0,1,3,13,5")
    port.read(100)
    port.advance(10.0)
    assert port.sim.firmware.count == 5  # nothing lit the second time
    port.close()
    port.open()  # reset
    assert port.sim.firmware.count == 0

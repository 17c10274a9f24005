"""The GWU (nichlock/rti) simulator follows its DEVICES.md §1.2 checklist."""

from __future__ import annotations

import pytest
import serial

import simulators  # noqa: F401


@pytest.fixture
def port():
    p = serial.serial_for_url("rtisim://gwu?time_scale=0", baudrate=115200, timeout=2.0)
    boot = p.read_until(b">")
    assert b"Serial initialized" in boot and boot.endswith(b"For help, press 'h'\r\n>")
    return p


def key(p, k: bytes) -> bytes:
    p.write(k)
    return p.read_until(b">")


def test_echo_prompt_and_unknown_key(port):
    assert key(port, b"?") == (b"?\r\nDid nothing; that key is not assigned to a command.\r\n"
                               b"\r\nEnter 'h' for help.\r\n>")
    assert b"!Please disable newlines!" in key(port, b"\n")


def test_stepping_wraps_and_guards(port):
    assert key(port, b"0") == b"0\r\nLED number: 0; on pin 1\r\n>"
    assert port.lit == {0}
    for _ in range(191):
        key(port, b"0")
    assert port.lit == {191}
    assert key(port, b"0") == b"0\r\n>"  # counter at 192: nothing
    assert key(port, b"x").startswith(b"x\r\nAll LEDs shut off")
    assert port.lit == frozenset()


def test_dialogues_block(port):
    port.write(b"r")
    assert b"Ring scan called" in port.read_until(b"(c to cancel.)\r\n")
    port.write(b"3")
    assert b"Enter channel" in port.read_until(b"(c to cancel.)\r\n")
    port.write(b"2")  # ring 3 of the white channel (the firmware routes r to a column)
    port.read_until(b"2\r\n")
    assert len(port.lit) == 8 and all(64 <= i < 128 for i in port.lit)
    port.read_until(b">")
    assert port.lit == frozenset()


def test_help_and_ram(port):
    assert b"RAM bytes remaining" in key(port, b"m")
    assert b"Commands:" in key(port, b"h")


def test_wrong_line_rate_gives_garbage():
    p = serial.serial_for_url("rtisim://gwu?time_scale=0", baudrate=9600, timeout=2.0)
    assert b"Serial initialized" not in p.read(200)  # a 115200 banner read at 9600

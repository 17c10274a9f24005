"""The minirti (§1.5a) and Elexol (§1.1) simulators follow their checklists."""

from __future__ import annotations

import serial

import simulators  # noqa: F401


def test_minirti_frame_ack_and_short_frame():
    p = serial.serial_for_url("rtisim://minirti?time_scale=0", timeout=0.5)
    p.advance(1.0)
    p.write(b"junk")
    p.write(b"\x42\x42" + bytes(7))  # 0x42 inside a frame is mask data
    assert p.read(2) == b"\x01"
    assert p.sim.firmware.mask == b"\x42" + bytes(7)
    assert p.lit == {1, 6}
    p.write(b"\x42\x00\x01")  # short frame: dropped after frame_timeout_ms
    assert p.read(1) == b""
    p.advance(0.2)
    p.write(b"\x42" + bytes(8))
    assert p.read(1) == b"\x01" and p.lit == frozenset()
    assert len(p.sim.firmware.frames) == 2


def test_elexol_ports_identify_and_no_reset_on_open():
    p = serial.serial_for_url("rtisim://elexol?time_scale=0", timeout=0.3)
    p.write(b"?")
    assert p.readline() == b"USB I/O 24R1\r\n"
    p.write(b"!A\x00A\x01B\x08C\x00")
    assert p.read(10) == b""  # writes never answer
    assert p.sim.firmware.ports == {"A": 1, "B": 8, "C": 0}
    assert p.sim.firmware.map_entry == 0 and p.lit == {0}
    p.write(b"b")
    assert p.read(1) == b"\x08"
    p.close()
    p.open()
    assert p.lit == {0}  # not an Arduino: the latches keep their state
    p.write(b"A\xffB\xffC\xff")
    p.advance(0.01)
    assert p.lit == frozenset(range(76))


def test_elexol_ident_knob():
    p = serial.serial_for_url("rtisim://elexol?time_scale=0&ident=USB%20I/O%2024f2", timeout=0.3)
    p.write(b"?")
    assert p.readline() == b"USB I/O 24f2\r\n"

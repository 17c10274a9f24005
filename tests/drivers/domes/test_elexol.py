"""Wire-exact traffic of the Elexol / RTI Acquire driver (DEVICES.md §1.1)."""

from __future__ import annotations

import pytest

from drivers.domes.elexol import nominal_led_map, read_led_map
from rtiacq.core.errors import DeviceError


def test_connect_traffic(open_driver):
    drv = open_driver("elexol", driver_kw={"record": True})
    assert drv.transport.transcript == [
        ("out", b"?"), ("in", b"USB I/O 24R1\r\n"),
        ("out", b"!A\x00!B\x00!C\x00" + b"A\x00B\x00C\x00" + b"abc"), ("in", b"\x00\x00\x00")]
    fw = drv.transport.port.sim.firmware
    assert fw.directions == {"A": 0, "B": 0, "C": 0}


def test_led_is_one_triple_read_back(open_driver):
    drv = open_driver("elexol", driver_kw={"record": True})
    tr = drv.transport.transcript
    tr.clear()
    drv.led_on(20)
    a, b, c = nominal_led_map()[20]
    assert tr == [("out", bytes([0x41, a, 0x42, b, 0x43, c]) + b"abc"), ("in", bytes([a, b, c]))]
    assert drv.transport.port.sim.firmware.map_entry == 20


def test_real_led_map(open_driver, shared_data):
    path = shared_data / "domes" / "rtiacquire" / "led-maps.txt"
    triples = read_led_map(path)
    assert len(triples) == 76 and triples[0] == (0x01, 0x08, 0x00)
    drv = open_driver("elexol", driver_kw={"led_map": path, "record": True}, led_map=path)
    assert drv.led_count == 76
    drv.transport.transcript.clear()
    drv.led_on(1)
    assert drv.transport.transcript[0] == ("out", b"A\x01B\x80C\x00abc")
    assert drv.transport.port.lit == {1}


def test_wrong_identity_is_rejected(open_driver):
    with pytest.raises(DeviceError, match="USB I/O 24f2"):
        open_driver("elexol", ident="USB I/O 24f2")

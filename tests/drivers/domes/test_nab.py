"""Wire-exact traffic of the Nab "RTI v1.0" driver (DEVICES.md §1.3)."""

from __future__ import annotations


def test_banner_then_all_off(open_driver):
    drv = open_driver("nab", driver_kw={"record": True})
    tr = drv.transport.transcript
    boot = tr[0][1]
    assert boot.startswith(b"<UV Turned off.>\r\n<All lights turned on.>\r\n")
    assert boot.count(b"\r\n") == 15  # two state lines + the 13-line banner
    assert tr[1:] == [("out", b"<99>"), ("in", b"<INCORRECT FUNCTION CALL: 99>\r\n"),
                      ("out", b"<0>"),
                      ("in", b"<UV Turned off.>\r\n<All lights turned off.>\r\n")]


def test_single_led_and_uv(open_driver):
    drv = open_driver("nab", driver_kw={"record": True})
    tr = drv.transport.transcript
    tr.clear()
    drv.led_on(13)
    assert tr == [("out", b"<3,13>"),
                  ("in", b"<UV Turned off.>\r\n<All lights turned off.>\r\n"
                         b"<Single LED turned on, number: 13, row: 1, column: 5>\r\n")]
    tr.clear()
    drv.led_on(64)
    assert tr == [("out", b"<2>"),
                  ("in", b"<UV Turned off.>\r\n<All lights turned off.>\r\n<UV Turned on.>\r\n")]
    assert drv.transport.port.lit == {64}


def test_shutter_takes_550_ms(open_driver):
    drv = open_driver("nab", driver_kw={"record": True})
    drv.transport.transcript.clear()
    t0 = drv.clock.now()
    drv.shutter(50)
    assert drv.transport.transcript == [("out", b"<6>"), ("in", b"<Shutter triggered.>\r\n")]
    assert drv.clock.now() - t0 >= 0.55


def test_shutter_time_is_fixed(open_driver):
    import pytest

    from rtiacq.core.errors import RtiacqWarning
    drv = open_driver("nab")
    with pytest.warns(RtiacqWarning, match="fixed at 50 ms"):
        drv.shutter(200)


def test_firmware_rti_sequence_in_virtual_time(open_driver):
    import time
    drv = open_driver("nab")
    t0, w0 = drv.clock.now(), time.perf_counter()
    assert drv.rti_capture(0) == 64
    assert drv.clock.now() - t0 >= 64 * 0.55  # ≥ 35.2 s of device time ...
    assert time.perf_counter() - w0 < 1.0  # ... in well under a second
    assert drv.transport.port.lit == frozenset()  # the firmware relit all white; driver: off
    shots = [e for e in drv.transport.port.sim.events if e[1] == "shutter"]
    assert len(shots) == 64


def test_uvf_photo(open_driver):
    drv = open_driver("nab")
    drv.uvf_photo(200)
    assert drv.transport.port.lit == frozenset()

"""The serial transport: typed errors, line states before open, timeouts on the port clock,
reopen, baud change without a reset."""

from __future__ import annotations

import pytest

import simulators  # noqa: F401
from drivers.errors import DeviceLost, DeviceTimeout
from drivers.transport import Transport


def test_bad_url_and_unopenable_port_are_typed():
    with pytest.raises(DeviceLost) as info:
        Transport("rtisim://nosuch", baudrate=9600, device="nab").open()
    assert info.value.device == "nab" and info.value.port == "rtisim://nosuch"
    assert "bad port URL" in str(info.value)
    with pytest.raises(DeviceLost, match="cannot open the port"):
        Transport("/dev/does-not-exist", baudrate=9600, device="gwu").open()


def test_dtr_rts_set_before_open():
    t = Transport("loop://", baudrate=9600, device="x", dtr=False, rts=False)
    t.open()
    assert t.port.dsr is False and t.port.cts is False  # loop:// mirrors DTR→DSR, RTS→CTS
    t2 = Transport("loop://", baudrate=9600, device="x")
    t2.open()
    assert t2.port.dsr is True  # pyserial's default: asserted


def test_read_timeouts_follow_the_port_clock():
    t = Transport("rtisim://elexol?time_scale=0", baudrate=38400, device="elexol")
    t.open()
    t0 = t.clock.now()
    with pytest.raises(DeviceTimeout) as info:
        t.read_until(b"\r\n", 3.0, what="identify reply")
    assert t.clock.now() - t0 == pytest.approx(3.0)  # virtual seconds, no wall wait
    assert "identify reply" in str(info.value) and "elexol" in str(info.value)
    t.write(b"?")
    assert t.read_until(b"\r\n", 0.5) == b"USB I/O 24R1\r\n"
    with pytest.raises(DeviceTimeout):
        t.read_exact(3, 0.2)


def test_reopen_waits_for_the_device_to_come_back():
    t = Transport("rtisim://rtiacq?time_scale=0", baudrate=115200, device="rtiacq")
    t.open()
    sim = t.port.sim
    sim.vanish()
    sim.set_knobs(back_after_ms=1500)
    with pytest.raises(DeviceLost, match="port lost"):
        t.write(b"PING\n")
    t0 = t.clock.now()
    t.reopen(within_s=5.0)
    assert 1.5 <= t.clock.now() - t0 < 2.0
    assert sim.resets == 2
    sim.vanish()
    sim.set_knobs(back_after_ms=0)
    with pytest.raises(DeviceLost, match="not back within 2 s"):
        t.reopen(within_s=2.0)


def test_baud_change_keeps_the_port_open():
    t = Transport("rtisim://nab?time_scale=0", baudrate=115200, device="nab")
    t.open()
    resets = t.port.sim.resets
    t.set_baudrate(9600)
    assert t.port.is_open and t.port.sim.resets == resets  # no second reset


def test_transcript_merges_directions():
    t = Transport("rtisim://elexol?time_scale=0", baudrate=38400, device="elexol", record=True)
    t.open()
    t.write(b"?")
    t.write(b"a")
    t.read_exact(15, 0.5)
    assert t.transcript == [("out", b"?a"), ("in", b"USB I/O 24R1\r\n\x00")]


def test_driver_passes_line_states_before_open():
    from drivers.domes import driver_class
    drv = driver_class("rtipy")("loop://", dtr=False, rts=False)
    drv.transport.open()
    assert drv.transport.port.dsr is False and drv.transport.port.cts is False

"""``rtisim://`` URL knobs and the virtual clock (DEVICES.md §2a, §4)."""

from __future__ import annotations

import time

import pytest
import serial

import simulators  # noqa: F401
from simulators.devices.clock import ManualClock
from simulators.devices.knobs import parse_url


def test_defaults_and_parsing():
    k = parse_url("rtisim://rtipy?time_scale=100&boot_ms=2000&drop_every=500&seed=7")
    assert (k.model, k.time_scale, k.boot_ms, k.drop_every, k.seed) == ("rtipy", 100, 2000, 500, 7)
    assert parse_url("rtisim://elexol").boot_ms == 0
    assert parse_url("rtisim://rtiacq").boot_ms == 500
    assert parse_url("rtisim://rtiacq").watchdog_ms == 10000
    assert parse_url("rtisim://nab").watchdog_ms == 0
    assert parse_url("rtisim://nab?dead_led=3,17").dead_led == (3, 17)


@pytest.mark.parametrize("url", ["rtisim://nosuch", "rtisim://nab?bogus=1",
                                 "rtisim://nab?boot_ms=fast", "rtisim://nab?latency_ms=-3"])
def test_bad_urls_raise_valueerror_at_open(url):
    with pytest.raises(ValueError):
        serial.serial_for_url(url)


def test_manual_clock_moves_only_when_advanced():
    port = serial.serial_for_url("rtisim://rtiacq?time_scale=0", timeout=0)
    assert port.read(100) == b""  # still booting: nothing, and no time passes
    assert port.clock.now() == 0.0
    port.advance(0.499)
    assert port.in_waiting == 0
    port.advance(0.01 + 27 * 10 / 115200)
    assert port.read(100) == b"# RTIACQ-REF boot fw=1.0.0\n"


def test_injected_clock():
    port = serial.serial_for_url("rtisim://nab", do_not_open=True)
    clock = ManualClock(start=100.0)
    port.clock = clock
    port.open()
    port.timeout = 5.0
    line = port.read_until(b"\r\n")
    assert line == b"<UV Turned off.>\r\n"
    assert clock.now() > 101.0  # boot 1 s plus the bytes at 9600 baud


def test_time_scale_runs_faster_than_wall_time():
    port = serial.serial_for_url("rtisim://nab?time_scale=50", timeout=3.0)
    w0 = time.perf_counter()
    port.read_until(b"<All lights turned on.>\r\n")
    assert time.perf_counter() - w0 < 0.2  # 1 s boot + 42 bytes at 9600, 50× faster
    assert port.lit == frozenset(range(64))


def test_wire_time_at_the_model_baud():
    port = serial.serial_for_url("rtisim://minirti?time_scale=0&settle_ms=20", timeout=1)
    port.advance(1.0)
    t0 = port.clock.now()
    port.write(b"\x42" + bytes(8))
    assert port.read(1) == b"\x01"
    # 9 bytes out + settle + 1 byte back, 10 bit times each at 9600 baud
    assert port.clock.now() - t0 == pytest.approx(10 * 10 / 9600 + 0.020, abs=1e-6)


def test_latency_and_spikes():
    port = serial.serial_for_url("rtisim://elexol?time_scale=0&latency_ms=30&"
                                 "latency_spike_ms=200&spike_every=2", timeout=1)
    times = []
    for _ in range(2):
        t0 = port.clock.now()
        port.write(b"?")
        port.read_until(b"\r\n")
        times.append(port.clock.now() - t0)
    wire = 15 * 10 / 38400
    assert times[0] == pytest.approx(0.030 + wire, abs=1e-6)
    assert times[1] == pytest.approx(0.230 + wire, abs=1e-6)


def test_vanish_and_come_back_after_a_reset():
    port = serial.serial_for_url("rtisim://nab?time_scale=0&vanish_after=2&back_after_ms=500",
                                 timeout=5)
    port.read(2000)
    port.write(b"<3,4>")
    assert port.read_until(b"column: 4>\r\n").endswith(b"column: 4>\r\n")
    port.write(b"<0>")  # the second command: the controller vanishes once it is parsed
    with pytest.raises(serial.SerialException):
        port.read(10)
    assert port.lit == frozenset()  # unplugged: no power
    port.close()
    with pytest.raises(serial.SerialException):
        port.open()  # not back yet
    port.advance(0.6)
    port.open()
    assert port.sim.resets == 2
    assert port.read_until(b"\r\n") == b"<UV Turned off.>\r\n"  # booted again


def test_boot_loss_and_bytes_during_boot():
    port = serial.serial_for_url("rtisim://elexol?time_scale=0&boot_ms=100&boot_loss=2",
                                 timeout=0.5)
    port.write(b"?")  # during boot: lost
    port.advance(0.2)
    port.write(b"??")  # the two boot_loss bytes
    assert port.read(20) == b""
    port.write(b"?")
    assert port.read_until(b"\r\n") == b"USB I/O 24R1\r\n"


def test_garble_is_seeded_and_repeatable():
    def run(seed):
        p = serial.serial_for_url(f"rtisim://elexol?time_scale=0&garble_every=3&seed={seed}",
                                  timeout=0.2)
        p.write(b"?")
        return p.read(14)
    assert run(7) == run(7)
    assert run(7) != b"USB I/O 24R1\r\n"

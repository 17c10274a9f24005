"""The reference-protocol simulator follows DEVICES.md §2 rule by rule."""

from __future__ import annotations

import pytest
import serial

import simulators  # noqa: F401
from simulators.devices.rtiacq_ref import checksum


@pytest.fixture
def port():
    p = serial.serial_for_url("rtisim://rtiacq?time_scale=0&dead_led=17", timeout=1.0)
    assert p.readline() == b"# RTIACQ-REF boot fw=1.0.0\n"
    return p


def ask(p, line: bytes) -> bytes:
    p.write(line + b"\n")
    return p.readline()


def test_documented_exchange(port):
    assert ask(port, b"@1 ID?") == (b"@1 OK model=RTIACQ-REF fw=1.0.0 proto=1 leds=64 "
                                    b"bands=WHITE,UV365,IR940\n")
    assert ask(port, b"@2 BAND WHITE") == b"@2 OK\n"
    assert ask(port, b"@3 LED 17 255*2A") == b"@3 OK*57\n"
    t0 = port.clock.now()
    assert ask(port, b"@4 SHUTTER 120") == b"@4 OK\n"
    assert port.clock.now() - t0 >= 0.120
    assert ask(port, b"@5 LED 99 255") == b"@5 ERR 3 out of range\n"
    assert ask(port, b"@6 LED 18 255") == b"@6 ERR 9 led fault led=18\n"  # index 17 is dead
    assert port.lit == frozenset()
    assert ask(port, b"@7 OFF") == b"@7 OK\n"


def test_errors(port):
    assert ask(port, b"FLY") == b"ERR 1 unknown command\n"
    assert ask(port, b"LED 1") == b"ERR 2 bad argument\n"
    assert ask(port, b"LED x 3") == b"ERR 2 bad argument\n"
    assert ask(port, b"@9 PING*00") == b"@9 ERR 4 checksum*" + \
        f"{checksum(b'@9 ERR 4 checksum'):02X}".encode() + b"\n"
    assert ask(port, b"PING " + b"x" * 130) == b"ERR 5 line too long\n"
    assert ask(port, b"PI\x01NG") == b"ERR 6 framing\n"
    assert ask(port, b"BAND GREEN") == b"ERR 3 out of range\n"
    assert ask(port, b"SHUTTER 0") == b"ERR 3 out of range\n"


def test_empty_line_no_reply_and_cr_ignored(port):
    port.write(b"\n")
    port.timeout = 0.3
    assert port.readline() == b""
    assert ask(port, b"@4 PING\r") == b"@4 OK\n"


def test_led_selects_one_in_band_and_band_switch_turns_off(port):
    ask(port, b"BAND UV365")
    ask(port, b"LED 3 200")
    assert port.lit == {64 + 2}
    ask(port, b"LED 5 200")
    assert port.lit == {64 + 4}
    ask(port, b"BAND IR940")
    assert port.lit == frozenset()


def test_watchdog_and_status(port):
    assert ask(port, b"WDT 2") == b"OK\n"
    ask(port, b"LED 1 255")
    port.advance(1.5)
    assert ask(port, b"PING") == b"OK\n"
    port.advance(1.5)
    assert port.lit == {0}
    port.advance(1.0)
    assert port.lit == frozenset()  # 2 s without a request
    assert b"tripped=1" in ask(port, b"STATUS?")
    assert b"tripped=0" in ask(port, b"STATUS?")  # cleared by reading


def test_max_on(port):
    ask(port, b"WDT 600")
    ask(port, b"MAXON 3")
    assert ask(port, b"MAXON?") == b"OK maxon=3\n"
    ask(port, b"LED 2 255")
    for _ in range(4):
        port.advance(1.0)
        ask(port, b"PING")
    assert port.lit == frozenset()
    assert b"tripped=1" in ask(port, b"STATUS?")


def test_settle_and_lines_within_128_bytes(port):
    assert ask(port, b"SETTLE?") == b"OK settle_ms=20\n"
    reply = ask(port, b"@12345 ID?*" + f"{checksum(b'@12345 ID?'):02X}".encode())
    assert len(reply) <= 128 and reply.startswith(b"@12345 OK model=")

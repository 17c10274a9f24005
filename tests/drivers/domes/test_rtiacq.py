"""Wire-exact traffic of the rtiacq reference-protocol driver (DEVICES.md §2)."""

from __future__ import annotations

import pytest

from drivers.domes.rtiacq import checksum
from drivers.errors import ProtocolError


def test_checksum_matches_the_documented_example():
    assert checksum("@3 LED 17 255") == "2A"
    assert checksum("@3 OK") == "57"


def test_connect_traffic(open_driver):
    drv = open_driver("rtiacq", driver_kw={"record": True})
    tr = drv.transport.transcript
    assert tr[0] == ("in", b"# RTIACQ-REF boot fw=1.0.0\n")
    ping = "@1 PING"
    assert tr[1] == ("out", f"\n{ping}*{checksum(ping)}\n".encode())  # rule 3 resync
    assert tr[2] == ("in", f"@1 OK*{checksum('@1 OK')}\n".encode())
    ident = "@2 ID?"
    assert tr[3] == ("out", f"{ident}*{checksum(ident)}\n".encode())
    reply = "@2 OK model=RTIACQ-REF fw=1.0.0 proto=1 leds=64 bands=WHITE,UV365,IR940"
    assert tr[4] == ("in", f"{reply}*{checksum(reply)}\n".encode())


def test_led_band_and_off_lines(open_driver):
    drv = open_driver("rtiacq", driver_kw={"record": True})
    tr = drv.transport.transcript
    tr.clear()
    tag = drv._tag
    drv.led_on(64 + 16, level=200)  # band UV365, device LED 17
    lines = [f"@{tag + 1} BAND UV365", f"@{tag + 2} LED 17 200"]
    replies = [f"@{tag + 1} OK", f"@{tag + 2} OK"]
    want = []
    for line, rep in zip(lines, replies, strict=True):
        want += [("out", f"{line}*{checksum(line)}\n".encode()),
                 ("in", f"{rep}*{checksum(rep)}\n".encode())]
    assert tr == want
    assert drv.transport.port.sim.firmware.level == 200
    tr.clear()
    drv.all_off()
    line = f"@{tag + 3} OFF"
    assert tr[0] == ("out", f"{line}*{checksum(line)}\n".encode())


def test_without_checksums(open_driver):
    drv = open_driver("rtiacq", driver_kw={"record": True, "checksums": False})
    tr = drv.transport.transcript
    tr.clear()
    drv.led_on(0)
    assert tr[-2:] == [("out", f"@{drv._tag} LED 1 255\n".encode()),
                       ("in", f"@{drv._tag} OK\n".encode())]


def test_error_reply_is_a_typed_error(open_driver):
    drv = open_driver("rtiacq")
    with pytest.raises(ProtocolError, match="ERR 3 out of range") as info:
        drv.request("LED 99 255")
    assert info.value.device == "rtiacq" and info.value.port.startswith("rtisim://rtiacq")


def test_shutter_reply_waits_for_the_pulse(open_driver):
    drv = open_driver("rtiacq")
    t0 = drv.clock.now()
    drv.shutter(1500)  # longer than the 0.5 s reply timeout: the driver adds the pulse
    assert drv.clock.now() - t0 >= 1.5


def test_junk_on_the_line_is_resynced(open_driver):
    drv = open_driver("rtiacq")
    drv.transport.write(b"\x01\x02garbage")  # junk the device holds in its line buffer
    drv.led_on(4)  # first reply: ERR 6 framing (or a mismatch) → resync → retry
    assert drv.transport.port.lit == {4}

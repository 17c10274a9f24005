"""Wire-exact traffic of the GWU (nichlock/rti) driver (DEVICES.md §1.2)."""

from __future__ import annotations


def test_boot_banner_identifies(open_driver):
    drv = open_driver("gwu", driver_kw={"record": True})
    first = drv.transport.transcript[0]
    assert first[0] == "in"
    assert b"Reflectance Transformation Imager Serial Interface v1.0\r\n" in first[1]
    assert first[1].endswith(b"For help, press 'h'\r\n>")
    assert drv.transport.transcript[1:] == [
        ("out", b"?"), ("in", b"?\r\nDid nothing; that key is not assigned to a command.\r\n"
                              b"\r\nEnter 'h' for help.\r\n>"),
        ("out", b"x"), ("in", b"x\r\nAll LEDs shut off, active LED number reset to zero.\r\n>")]


def test_stepping_to_an_led(open_driver):
    drv = open_driver("gwu", driver_kw={"record": True})
    tr = drv.transport.transcript
    tr.clear()
    drv.led_on(1)
    assert tr == [("out", b"0"), ("in", b"0\r\nLED number: 0; on pin 1\r\n>"),
                  ("out", b"0"), ("in", b"0\r\nLED number: 1; on pin 2\r\n>")]
    tr.clear()
    drv.led_on(0)  # backwards: reset with x, then step once
    assert [d for _, d in tr if _ == "out"] == [b"x", b"0"]
    assert drv.transport.port.lit == {0}


def test_never_sends_a_line_ending(open_driver):
    drv = open_driver("gwu", driver_kw={"record": True})
    for i in (5, 70, 191):
        drv.led_on(i)
    drv.all_off()
    sent = b"".join(d for k, d in drv.transport.transcript if k == "out")
    assert b"\n" not in sent and b"\r" not in sent
    assert set(sent) <= set(b"0x?")  # never a key that opens a dialogue


def test_column_scan_pattern(open_driver):
    drv = open_driver("gwu")
    drv.column_scan(2)
    lit = [e[2] for e in drv.transport.port.sim.events if e[1] == "lit" and e[2]]
    assert len(lit) >= 8 and all(64 <= i < 128 for state in lit for i in state)
    assert drv.transport.port.lit == frozenset()

"""Wire-exact traffic of the minirti driver (DEVICES.md §1.5, §1.5a)."""

from __future__ import annotations

from drivers.domes.minirti import mask_for


def test_mask_bit_order():
    assert mask_for([0]) == b"\x80" + bytes(7)
    assert mask_for([9]) == b"\x00\x40" + bytes(6)
    assert mask_for([63]) == bytes(7) + b"\x01"


def test_frames_on_the_wire(open_driver):
    drv = open_driver("minirti", driver_kw={"record": True})
    tr = drv.transport.transcript
    assert tr == [("out", b"\x42" + bytes(8)), ("in", b"\x01")] * 2  # handshake + all off
    tr.clear()
    drv.led_on(9)
    assert tr == [("out", b"\x42\x00\x40" + bytes(6)), ("in", b"\x01")]
    fw = drv.transport.port.sim.firmware
    assert fw.mask == b"\x00\x40" + bytes(6)
    assert drv.transport.port.lit == {9}

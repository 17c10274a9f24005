"""Wire-exact traffic of the RTIPy driver (DEVICES.md §1.4)."""

from __future__ import annotations

import time

import pytest

from drivers.domes.rtipy import reply_for
from drivers.errors import Unsupported
from rtiacq.core.errors import RtiacqWarning


def test_reply_lengths_follow_the_doc():
    assert len(reply_for("T,3,0,5")) == 46
    assert len(reply_for("?")) == 40
    assert len(reply_for("L")) == 12 + 1 + 26 + 1 + 38


def test_timed_led_rounds_up_with_a_warning(open_driver):
    drv = open_driver("rtipy", driver_kw={"record": True})
    tr = drv.transport.transcript
    tr.clear()
    t0 = drv.clock.now()
    with pytest.warns(RtiacqWarning, match="rounded up to 2 s"):
        drv.led_on(12, on_time_s=1.5)
    assert tr == [("out", b"T,5,1,2"), ("in", b"I received: T,5,1,2 the instructionByte was: T")]
    assert drv.clock.now() - t0 >= 1.0  # the firmware acts after 1 s of line silence
    assert drv.transport.port.lit == {12}


def test_led_until_told_is_refused(open_driver):
    drv = open_driver("rtipy")
    with pytest.raises(Unsupported, match="until told"):
        drv.led_on(3)
    assert drv.transport.port.lit == frozenset()


def test_all_off_by_reopening(open_driver):
    drv = open_driver("rtipy")
    drv.led_on(7, on_time_s=30)
    resets = drv.transport.port.sim.resets
    drv.all_off()
    assert drv.transport.port.sim.resets == resets + 1  # reopened: the Uno reset
    assert drv.transport.port.lit == frozenset()


def test_capture_counter_needs_a_reset(open_driver):
    drv = open_driver("rtipy")
    w0 = time.perf_counter()
    drv.capture()
    sim = drv.transport.port.sim
    assert sim.firmware.count == 72 and len(sim.firmware.shots) == 72
    assert drv.clock.now() > 72 * 12  # ≈ 878 s of device time ...
    drv.capture(before_ms=10, after_ms=10)
    assert len(drv.transport.port.sim.firmware.shots) == 72  # fresh board after the reset
    assert time.perf_counter() - w0 < 1.0  # ... in well under a second

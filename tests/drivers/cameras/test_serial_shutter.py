"""Serial-line shutter (DEVICES.md §3a) on ``loop://`` and on a recording port."""

from __future__ import annotations

import pytest
import serial
from serial.urlhandler.protocol_loop import Serial as LoopSerial

from drivers.cameras.serial_shutter import LineMap, SerialShutter
from rtiacq.core.errors import InputError


class ManualClock:
    def __init__(self) -> None:
        self.t = 0.0

    def now(self) -> float:
        return self.t

    def sleep(self, s: float) -> None:
        self.t += s


class RecordingPort(LoopSerial):
    """loop:// that logs every modem-line change with the (virtual) time."""

    def __init__(self, *a, **kw) -> None:
        self.clock = ManualClock()
        self.changes: list[tuple[float, str, bool]] = []
        super().__init__(*a, **kw)

    def _update_rts_state(self) -> None:
        self.changes.append((self.clock.now(), "rts", self._rts_state))
        super()._update_rts_state()

    def _update_dtr_state(self) -> None:
        self.changes.append((self.clock.now(), "dtr", self._dtr_state))
        super()._update_dtr_state()


def recording() -> RecordingPort:
    p = RecordingPort(None)
    p.port = "loop://"  # unopened: the shutter sets the lines before opening
    return p


def test_loop_mirrors_show_released_then_pressed():
    sh = SerialShutter("loop://")
    sh.open()
    port = sh._port
    assert port.cts is False and port.dsr is False  # released from the start
    sh._set("rts", True)
    assert port.cts is True  # CTS mirrors RTS
    sh.fire(pulse_s=0.001)
    assert port.cts is False and port.dsr is False
    sh.close()


def test_pulse_with_focus_lead_timing():
    port = recording()
    sh = SerialShutter(port=port, focus_lead_s=0.01, focus_trail_s=0.01)
    sh.open()
    opened = len(port.changes)
    assert {(ln, s) for _, ln, s in port.changes} <= {("rts", False), ("dtr", False)}
    sh.fire(pulse_s=0.1)
    seq = port.changes[opened:]
    assert [(ln, s) for _, ln, s in seq][:4] == [("dtr", True), ("rts", True), ("rts", False),
                                                ("dtr", False)]
    t = [x[0] for x in seq]
    assert t[1] - t[0] == pytest.approx(0.01)  # focus leads by 10 ms
    assert t[2] - t[1] == pytest.approx(0.1)  # the pulse
    assert t[3] - t[2] == pytest.approx(0.01)  # focus held 10 ms after


def test_bulb_inverted_polarity_and_other_mapping():
    port = recording()
    sh = SerialShutter(port=port, lines=LineMap(shutter="dtr", focus=None, active_high=False))
    sh.open()
    start = len(port.changes)
    sh.fire(bulb_s=2.5)
    seq = [(round(t, 6), ln, s) for t, ln, s in port.changes[start:]]
    assert seq[0][1:] == ("dtr", False)  # active low: closing the contact = line low
    assert seq[1][1:] == ("dtr", True) and seq[1][0] - seq[0][0] == pytest.approx(2.5)
    assert all(ln == "dtr" for _, ln, _ in seq[:2])


def test_bad_configuration():
    with pytest.raises(InputError):
        LineMap(shutter="cts")
    with pytest.raises(InputError):
        LineMap(shutter="rts", focus="rts")
    with pytest.raises(serial.SerialException):
        serial.serial_for_url("loop://", do_not_open=True).read()

"""Serial-line shutter release (DEVICES.md §3a): modem lines of a USB-serial adapter
drive the focus and shutter contacts of a wired remote.

Default mapping (our choice, not a standard): RTS = shutter, DTR = focus, a line asserted
= contact closed. Mapping and polarity are configurable; the released state is set before
the port opens (``do_not_open=True``) where the platform allows.
"""

from __future__ import annotations

from dataclasses import dataclass

import serial

from drivers.clock import SYSTEM_CLOCK
from drivers.errors import DeviceLost
from rtiacq.core.errors import DeviceError, InputError


@dataclass(frozen=True)
class LineMap:
    """Which line is which contact, and whether asserting it closes the contact."""

    shutter: str = "rts"
    focus: str | None = "dtr"
    active_high: bool = True

    def __post_init__(self) -> None:
        for name in (self.shutter, self.focus):
            if name not in ("rts", "dtr", None):
                raise InputError(f"serial shutter line {name!r}: use 'rts' or 'dtr'")
        if self.shutter == self.focus:
            raise InputError("shutter and focus cannot share one line")


class SerialShutter:
    """Fire a camera through RTS/DTR.

    Parameters
    ----------
    url : str
        Port or pyserial URL (``loop://`` mirrors RTS→CTS and DTR→DSR for tests).
    lines : LineMap
        Line mapping and polarity.
    focus_lead_s, focus_trail_s : float
        Focus (wake) closed this long before the shutter, and held this long after (cceh
        firmware: 10 ms each).
    port : serial.SerialBase, optional
        An unopened port object to use instead of opening ``url`` (a recording port).
    """

    def __init__(self, url: str = "", *, lines: LineMap = LineMap(), focus_lead_s: float = 0.01,
                 focus_trail_s: float = 0.01, port=None) -> None:
        self.url = url or getattr(port, "portstr", "") or ""
        self.lines = lines
        self.focus_lead_s = focus_lead_s
        self.focus_trail_s = focus_trail_s
        self._port = port

    @property
    def clock(self):
        return getattr(self._port, "clock", None) or SYSTEM_CLOCK

    def _set(self, line: str | None, closed: bool) -> None:
        if line is None:
            return
        level = closed if self.lines.active_high else not closed
        try:
            setattr(self._port, line, level)
        except (serial.SerialException, OSError) as exc:
            raise DeviceError(f"cannot set {line.upper()} ({exc})", device="serial shutter",
                              port=self.url, hint="ptys and some adapters lack modem lines") \
                from None

    def open(self) -> None:
        """Open with both contacts released (set before opening)."""
        try:
            if self._port is None:
                self._port = serial.serial_for_url(self.url, do_not_open=True)
            released = not self.lines.active_high
            self._port.rts = released
            self._port.dtr = released
            if not self._port.is_open:
                self._port.open()
        except (ValueError, serial.SerialException, OSError) as exc:
            raise DeviceLost(f"cannot open the shutter port ({exc})", device="serial shutter",
                             port=self.url) from None

    def close(self) -> None:
        if self._port is not None and self._port.is_open:
            self.release()
            self._port.close()

    def __enter__(self):
        self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def release(self) -> None:
        """Both contacts open."""
        self._set(self.lines.shutter, False)
        self._set(self.lines.focus, False)

    def fire(self, *, pulse_s: float = 0.1, bulb_s: float | None = None) -> None:
        """Half press (focus lead), full press for ``pulse_s`` — or ``bulb_s`` in bulb mode —
        then release both. Contacts are released whatever happens."""
        hold = pulse_s if bulb_s is None else bulb_s
        if hold <= 0:
            raise InputError("shutter time must be > 0 s")
        clock = self.clock
        try:
            if self.lines.focus:
                self._set(self.lines.focus, True)
                clock.sleep(self.focus_lead_s)
            self._set(self.lines.shutter, True)
            clock.sleep(hold)
            self._set(self.lines.shutter, False)
            if self.lines.focus:
                clock.sleep(self.focus_trail_s)
                self._set(self.lines.focus, False)
        except BaseException:
            try:
                self.release()
            except DeviceError:
                pass
            raise

    def focus(self, seconds: float) -> None:
        """Half press only (wake the camera, autofocus) for ``seconds``."""
        if not self.lines.focus:
            raise InputError("no focus line configured")
        try:
            self._set(self.lines.focus, True)
            self.clock.sleep(seconds)
        finally:
            self._set(self.lines.focus, False)

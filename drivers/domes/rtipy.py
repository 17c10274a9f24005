"""Driver for the RTIPy micro dome, repo ``BeebBenjamin/RTIPy`` (DEVICES.md §1.4), 9600 baud.

The firmware takes a command when the line has been idle for 1 s and answers with a text of
known length and no line ending. It can only light an LED for whole seconds (a shorter time
is rounded up, with a warning), has no all-off command (the driver waits the timer out or
reopens the port, which resets the Uno) and never resets its capture counter except by a
reset. What it cannot express raises :class:`~drivers.errors.Unsupported`.
"""

from __future__ import annotations

import math
import re
import warnings

from drivers.domes.base import DomeDriver, DomeIdentity
from drivers.errors import DeviceTimeout, ProtocolError, Unsupported
from rtiacq.core.errors import RtiacqWarning

IDLE_S = 1.0
N_LEDS = 72


def led_position(index: int) -> tuple[int, int]:
    """rtiacq LED → LoLShield (x, y): x = 3 + index mod 10, y = index div 10."""
    return 3 + index % 10, index // 10


def reply_for(command: str) -> bytes:
    """The exact reply the firmware prints for ``command`` (§1.4)."""
    field0 = command.split(",")[0]
    text = f"I received: {command} the instructionByte was: {field0}"
    if field0 == "L":
        text += "I should be lighting an LED right now!"
    return text.encode("latin-1")


class RtipyDriver(DomeDriver):
    """Arduino Uno + LoLShield, 72 white LEDs, IR shutter only inside ``C``."""

    MODEL = "rtipy"
    BAUDRATE = 9600
    LED_COUNT = N_LEDS
    BOOT_WAIT_S = 2.0
    TIMEOUT_S = 0.5

    def __init__(self, url: str, **kw) -> None:
        super().__init__(url, **kw)
        self._lit_until = 0.0
        self._captured = False

    def _byte_s(self) -> float:
        return 10.0 / self.BAUDRATE

    def send(self, command: str) -> float:
        """Send one command, check its echo reply; return the clock time it was read."""
        t = self.transport
        t.flush_input()
        t.write(command.encode("latin-1"))
        want = reply_for(command)
        wait = (len(command) + len(want)) * self._byte_s() + IDLE_S + self.timeout_s
        got = t.read_exact(len(want), wait, what=f"reply to {command!r}")
        if got != want:
            raise self._error(ProtocolError, f"{command!r} answered {got!r}; the firmware may "
                              "have run another command")
        return self.clock.now()

    def _handshake(self) -> DomeIdentity:
        t = self.transport
        t.sleep(self.BOOT_WAIT_S)  # the Uno resets on open
        self._lit_until = 0.0
        self._captured = False
        got = b""
        for _ in range(3):  # '?' is no command (§1.6a); a burst survives lost bytes
            t.flush_input()
            t.write(b"?" * 8)
            got = t.listen(min_s=IDLE_S + 0.3, quiet_s=0.2, max_s=IDLE_S + 1.5)
            if re.search(rb"I received: \?+ the instructionByte was: \?+$", got):
                break
        else:
            raise self._error(DeviceTimeout, f"no 'I received:' answer to '?' (got {got!r})",
                              hint="is it an RTIPy dome at 9600 baud?")
        return DomeIdentity(model="rtipy", firmware=None, led_count=N_LEDS, bands=("WHITE",),
                            evidence="'?' → 'I received: ? the instructionByte was: ?' "
                                     "(the firmware has no identify)", confidence="likely")

    def _led_on(self, index: int, level: int, on_time_s: float | None) -> None:
        if on_time_s is None:
            raise self._error(Unsupported, "RTIPy cannot keep an LED on until told: every "
                              "light command is timed", hint="give on_time_s (whole seconds)")
        seconds = max(1, math.ceil(on_time_s - 1e-9))
        if seconds != on_time_s:
            warnings.warn(f"RTIPy lights LEDs for whole seconds: {on_time_s:g} s rounded up "
                          f"to {seconds} s", RtiacqWarning, stacklevel=3)
        self._wait_out()
        x, y = led_position(index)
        self._lit_until = self.send(f"T,{x},{y},{seconds}") + seconds

    def _wait_out(self) -> None:
        left = self._lit_until - self.clock.now()
        if left > 0:
            self.transport.sleep(left)

    def _all_off(self) -> None:
        left = self._lit_until - self.clock.now()
        if left <= 0:
            return
        if left <= self.BOOT_WAIT_S:
            self.transport.sleep(left)  # cheaper than a reset
        else:
            self._reset()
        self._lit_until = 0.0

    def _reset(self) -> None:
        """Reopen the port: the Uno resets (all off, capture counter cleared)."""
        self.transport.reopen(within_s=self.reconnect_s)
        self._handshake()

    def _recover(self) -> None:
        self._reset()

    def safe_off(self) -> None:
        try:
            if self.transport.is_open and self._lit_until > self.clock.now():
                self._reset()
        except Exception:  # noqa: BLE001 - safety path
            pass

    def capture(self, *, before_ms: int = 2000, after_ms: int = 10000, rows: tuple = (0, 8),
                cols: tuple = (3, 13), maximum: int = 72) -> float:
        """Run the firmware's ``C`` sequence; returns its duration (clock seconds).

        A second ``C`` in one power cycle would light nothing (the counter is never reset),
        so the driver resets the board first.
        """
        def run() -> float:
            if self._captured:
                self._reset()
            self._wait_out()
            cmd = f"C,{before_ms},{after_ms},{rows[0]},{rows[1]},{cols[0]},{cols[1]},{maximum}"
            t0 = self.send(cmd)
            self._captured = True
            n = min(maximum, (rows[1] - rows[0]) * (cols[1] - cols[0]))
            ir_s = 2 * (2000 + 27850 + 390 + 1580 + 410 + 3580 + 400 + 63200) / 1e6
            duration = n * ((before_ms + after_ms) / 1000.0 + ir_s)
            self._lit_until = t0 + duration
            self._wait_out()
            return duration
        return self._guarded(run)

    def shutter(self, ms: float) -> None:
        raise self._error(Unsupported, "RTIPy fires its IR shutter only inside a C capture",
                          hint="use capture(), or a serial-line / PTP trigger")

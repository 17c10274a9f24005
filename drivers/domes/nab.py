"""Driver for the "RTI v1.0" dome by Sjors H. Nab (DEVICES.md §1.3), 9600 baud.

Framed commands ``<f,arg>``; each reply is a fixed sequence of ``\\r\\n`` lines, checked
exactly. rtiacq LED 0–63 = white matrix LED n (row n div 8), LED 64 = the UV string.
The board lights every white LED at reset, so the driver switches all off right after the
banner.
"""

from __future__ import annotations

import warnings

from drivers.domes.base import DomeDriver, DomeIdentity
from drivers.errors import DeviceTimeout, ProtocolError
from rtiacq.core.errors import RtiacqWarning

SEP = "==================="
UV_OFF = "<UV Turned off.>"
ALL_OFF = "<All lights turned off.>"
ALL_ON = "<All lights turned on.>"
OFF_PAIR = [UV_OFF, ALL_OFF]
SHUTTER = "<Shutter triggered.>"
SHUTTER_S = 0.55


class NabDriver(DomeDriver):
    """Nab RTI v1.0 sketch: 64 white LEDs + UV, shutter on pin 14."""

    MODEL = "nab"
    BAUDRATE = 9600
    LED_COUNT = 65
    BANDS = ("WHITE", "UV365")
    HAS_SHUTTER = True
    TIMEOUT_S = 0.5
    LISTEN_MIN_S = 2.5
    LISTEN_MAX_S = 5.0

    def _line_time(self, n_bytes: int) -> float:
        return n_bytes * 10.0 / self.BAUDRATE

    def _expect(self, lines: list[str], *, extra_s: float = 0.0) -> None:
        t = self.transport
        for want in lines:
            raw = t.read_until(b"\r\n", self.TIMEOUT_S + self._line_time(len(want) + 2) + extra_s,
                               what=f"line {want!r}")
            got = raw[:-2].decode("latin-1")
            if got != want:
                raise self._error(ProtocolError, f"expected {want!r}, got {got!r}")

    def command(self, frame: str, lines: list[str], *, extra_s: float = 0.0) -> None:
        """Send ``frame`` (e.g. ``<3,5>``) and check the reply lines exactly."""
        t = self.transport
        t.flush_input()
        t.write(frame.encode("ascii"))
        self._expect(lines, extra_s=extra_s + self._line_time(len(frame)))

    def _handshake(self) -> DomeIdentity:
        t = self.transport
        text = t.listen(min_s=self.LISTEN_MIN_S, quiet_s=0.5, max_s=self.LISTEN_MAX_S)
        last = None
        for _ in range(6):  # <99> changes nothing; repeat while bytes get lost after reset
            try:
                t.flush_input()
                t.write(b"<99>")
                self._expect_eventually("<INCORRECT FUNCTION CALL: 99>")
                break
            except (DeviceTimeout, ProtocolError) as exc:
                last = exc
        else:
            raise self._error(DeviceTimeout, f"no answer to <99> ({last.detail})",
                              hint="is it a Nab RTI v1.0 dome at 9600 baud?")
        if b"RTI-Dome intialized" in text:
            version = "1.0" if b"Software Version: 1.0" in text else None
            evidence, confidence = "boot banner: RTI-Dome intialized", "certain"
        else:
            version = None
            evidence, confidence = "<99> → <INCORRECT FUNCTION CALL: 99>", "likely"
        return DomeIdentity(model="nab", firmware=version, led_count=65, bands=self.BANDS,
                            evidence=evidence, confidence=confidence)

    def _expect_eventually(self, want: str) -> None:
        """Read lines until ``want`` (other lines: replies to junk frames) or time out."""
        clock = self.clock
        deadline = clock.now() + self.TIMEOUT_S + self._line_time(64)
        while True:
            left = deadline - clock.now()
            if left <= 0:
                raise self._error(DeviceTimeout, f"no line {want!r}")
            raw = self.transport.read_until(b"\r\n", left, what=f"line {want!r}")
            if raw[:-2].decode("latin-1") == want:
                return

    def _led_on(self, index: int, level: int, on_time_s: float | None) -> None:
        if index == 64:
            self.command("<2>", [*OFF_PAIR, "<UV Turned on.>"])
            return
        row, col = divmod(index, 8)
        self.command(f"<3,{index}>", [*OFF_PAIR, f"<Single LED turned on, number: {index}, "
                                      f"row: {row}, column: {col}>"])

    def _all_off(self) -> None:
        self.command("<0>", OFF_PAIR)

    def _shutter(self, ms: float) -> None:
        if abs(ms - 50.0) > 1e-6:
            warnings.warn(f"the Nab firmware's shutter pulse is fixed at 50 ms ({ms:g} ms "
                          "asked)", RtiacqWarning, stacklevel=4)
        # the firmware's pulse is fixed at 50 ms, then 500 ms of "camera processing"
        self.command("<6>", [SHUTTER], extra_s=SHUTTER_S)

    def uvf_photo(self, wait_ms: int) -> None:
        """``<4,t>``: UV on, shutter, wait, UV off; then all off (the firmware relights white)."""
        lines = [SEP, "<Initialising UVF photograph>", *OFF_PAIR, *OFF_PAIR, "<UV Turned on.>",
                 SHUTTER, UV_OFF, UV_OFF, ALL_ON, "<UVF Photograph taken>", SEP]
        self._guarded(self.command, f"<4,{int(wait_ms)}>", lines,
                      extra_s=SHUTTER_S + wait_ms / 1000.0)
        self.all_off()

    def rti_capture(self, wait_ms: int) -> int:
        """``<5,t>``: the firmware's 64-LED sequence (≈ 64 × (0.55 s + t)); then all off.

        Returns the number of shutter pulses reported (64).
        """
        per_led = SHUTTER_S + wait_ms / 1000.0
        total_s = 64 * (550 + int(wait_ms)) // 1000
        head = [*OFF_PAIR, SEP, "<RTI Capture Initialised>",
                f"<Time to completion: {total_s // 60} minutes and {total_s % 60} seconds>"]

        def run() -> int:
            self.command(f"<5,{int(wait_ms)}>", head)
            shots = 0
            for row in range(8):
                self._expect([f"<Completion: {12 * row}%>"], extra_s=per_led)
                for _ in range(8):
                    self._expect([SHUTTER], extra_s=per_led)
                    shots += 1
            self._expect([UV_OFF, ALL_ON, "<RTI Capture Completed>", SEP], extra_s=per_led)
            return shots

        shots = self._guarded(run)
        self.all_off()
        return shots

"""Driver for the GWU three-band dome, repo ``nichlock/rti`` (DEVICES.md §1.2), 115200 baud.

One key per command; the firmware echoes the key on its own line, answers, and ends with
``>``. An LED is reached only by stepping: ``x`` (all off, counter 0) then ``0`` once per
LED up to it. rtiacq index = firmware LED object (0–63 UV, 64–127 white, 128–191 IR).
"""

from __future__ import annotations

import re

from drivers.domes.base import DomeDriver, DomeIdentity
from drivers.errors import DeviceTimeout, ProtocolError
from rtiacq.core.errors import InputError

BANNER_KEY = b"Reflectance Transformation Imager Serial Interface v1.0"
NOTHING = b"Did nothing; that key is not assigned to a command."
OFF_TEXT = b"All LEDs shut off, active LED number reset to zero."
_LED_RE = re.compile(rb"LED number: (\d+); on pin (\d+)")


class GwuDriver(DomeDriver):
    """nichlock/rti firmware v1.0 (Arduino Mega)."""

    MODEL = "gwu"
    BAUDRATE = 115200
    LED_COUNT = 192
    BANDS = ("UV365", "WHITE", "IR945")
    TIMEOUT_S = 0.5
    LISTEN_MIN_S = 2.5
    LISTEN_MAX_S = 5.0

    def __init__(self, url: str, **kw) -> None:
        super().__init__(url, **kw)
        self.counter: int | None = None

    def _key(self, key: bytes) -> bytes:
        """Send one key; return the reply text between the echo line and the ``>`` prompt."""
        t = self.transport
        t.write(key)
        raw = t.read_until(b">", self.TIMEOUT_S, what=f"reply to key {key!r}")
        echo = key + b"\r\n"
        if not raw.startswith(echo):
            raise self._error(ProtocolError, f"key {key!r} echoed as {raw[:8]!r}")
        return raw[len(echo):-1]

    def _handshake(self) -> DomeIdentity:
        t = self.transport
        text = t.listen(min_s=self.LISTEN_MIN_S, quiet_s=0.5, max_s=self.LISTEN_MAX_S)
        self.counter = None
        reply = b""
        for _ in range(8):  # '?' is no key: "Did nothing"; repeat while bytes get lost
            t.flush_input()
            try:
                reply = self._key(b"?")
            except (DeviceTimeout, ProtocolError):
                continue
            if NOTHING in reply:
                break
        else:
            if BANNER_KEY not in text:
                raise self._error(DeviceTimeout, f"no GWU banner and no 'Did nothing' answer "
                                  f"to '?' (last reply {reply!r})")
        if BANNER_KEY in text:
            evidence, confidence = "boot banner: " + BANNER_KEY.decode(), "certain"
        else:
            evidence = "echo of '?' + 'Did nothing; that key is not assigned to a command.'"
            confidence = "likely"
        return DomeIdentity(model="gwu", firmware="1.0", led_count=192, bands=self.BANDS,
                            evidence=evidence, confidence=confidence)

    def _all_off(self) -> None:
        reply = self._key(b"x")
        if OFF_TEXT not in reply:
            raise self._error(ProtocolError, f"'x' answered {reply!r}")
        self.counter = 0

    def _step(self, key: bytes) -> int:
        """One ``0`` step. The echo says the device took our key, so a garbled reply text
        still means the counter moved by one."""
        reply = self._key(key)
        expect = self.counter
        m = _LED_RE.search(reply)
        if m and int(m.group(1)) == expect and int(m.group(2)) == expect % 8 + 1:
            return expect
        want = f"LED number: {expect}; on pin {expect % 8 + 1}\r\n".encode()
        if len(reply) == len(want):
            return expect  # text garbled, key echoed correctly and nothing lost: it stepped
        self.counter = None
        raise self._error(ProtocolError, f"{key!r} answered {reply!r}, expected "
                          f"'LED number: {expect}'")

    def _led_on(self, index: int, level: int, on_time_s: float | None) -> None:
        if self.counter is None or self.counter > index + 1:
            self._all_off()
        if self.counter == index + 1:
            return  # the last step lit exactly this LED
        n = -1
        while self.counter < index + 1:
            n = self._step(b"0")
            self.counter = n + 1
        if n != index:
            self.counter = None
            raise self._error(ProtocolError, f"stepped to LED {n}, wanted {index}")

    def column_scan(self, channel: int) -> None:
        """The firmware's test pattern on channel 1–3 (keys ``1``–``3``); all off after."""
        if channel not in (1, 2, 3):
            raise InputError(f"GWU channel {channel} out of range (1-3)")

        def run() -> None:
            t = self.transport
            t.flush_input()
            t.write(str(channel).encode())
            raw = t.read_until(b">", self.TIMEOUT_S + 8 * 0.1 + 0.5, what="column scan")
            if f"Column scanning on channel {channel}".encode() not in raw:
                raise self._error(ProtocolError, f"column scan answered {raw!r}")
        self._guarded(run)
        self.all_off()

    def _recover(self) -> None:
        """Let late replies drain; if the last one is a complete step reply, the counter
        is known again, otherwise the next LED starts over from ``x``."""
        late = self.transport.listen(min_s=0.0, quiet_s=self.RECOVER_QUIET_S, max_s=4.0)
        self.transport.flush_input()
        self.counter = None
        m = re.search(rb"0\r\nLED number: (\d+); on pin (\d+)\r\n>$", late)
        if m and int(m.group(2)) == int(m.group(1)) % 8 + 1:
            self.counter = int(m.group(1)) + 1

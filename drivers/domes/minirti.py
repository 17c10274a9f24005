"""Driver for the minirti dome (DEVICES.md §1.5, §1.5a), 9600 baud.

``0x42`` then 8 mask bytes (LED i = bit 7 − (i mod 8) of byte i div 8); the controller
answers ``0x01`` when the new mask is lit. The published host waits for ever; this driver
reads with a timeout (settle + 0.5 s) and resends the whole frame, which is safe because a
frame sets absolute state.
"""

from __future__ import annotations

from drivers.domes.base import DomeDriver, DomeIdentity
from drivers.errors import DeviceTimeout

N_LEDS = 64


def mask_for(leds) -> bytes:
    """8-byte mask with the bits of ``leds`` (0-based) set, MSB first."""
    mask = bytearray(8)
    for i in leds:
        mask[i // 8] |= 0x80 >> (i % 8)
    return bytes(mask)


class MinirtiDriver(DomeDriver):
    """minirti controller (firmware unpublished; no identity)."""

    MODEL = "minirti"
    BAUDRATE = 9600
    LED_COUNT = N_LEDS
    OPEN_WAIT_S = 1.5
    SETTLE_S = 0.02
    TIMEOUT_S = 0.5

    def frame(self, mask: bytes) -> None:
        """Send one frame and wait for the ``0x01`` acknowledgement."""
        t = self.transport
        t.flush_input()
        t.write(b"\x42" + bytes(mask))
        wait = self.SETTLE_S + self.timeout_s + 9 * 10.0 / self.BAUDRATE
        clock = self.clock
        deadline = clock.now() + wait
        while True:
            left = deadline - clock.now()
            if left <= 0:
                raise self._error(DeviceTimeout, f"no 0x01 acknowledgement within {wait:.2f} s")
            if t.read(1, left) == b"\x01":
                return

    def _handshake(self) -> DomeIdentity:
        self.transport.sleep(self.OPEN_WAIT_S)  # "bytes get lost" before this
        last = None
        for _ in range(3):
            try:
                self.frame(bytes(8))
                break
            except DeviceTimeout as exc:
                last = exc
        else:
            raise self._error(DeviceTimeout, f"no acknowledgement of an all-off frame "
                              f"({last.detail})", hint="is it a minirti controller at 9600?")
        return DomeIdentity(model="minirti", firmware=None, led_count=N_LEDS, bands=("WHITE",),
                            evidence="0x01 acknowledgement of an all-off frame (0x42 + 8 × 00)",
                            confidence="assumed")

    def _led_on(self, index: int, level: int, on_time_s: float | None) -> None:
        self.frame(mask_for([index]))

    def _all_off(self) -> None:
        self.frame(bytes(8))

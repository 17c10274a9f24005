"""Simulated minirti controller (DEVICES.md §1.5a), written from the host's expectations.

``0x42`` + 8 mask bytes (LED i = bit 7 − (i mod 8) of byte i div 8), one ``0x01`` when the
new mask is lit and stable. Sends nothing else, ever.
"""

from __future__ import annotations

from simulators.devices.engine import Delay, Read

BAUD = 9600
N_LEDS = 64


def mask_to_leds(mask: bytes) -> list[int]:
    return [i for i in range(N_LEDS) if mask[i // 8] & (0x80 >> (i % 8))]


class MinirtiFirmware:
    """§1.5a; state for tests: ``mask`` (8 bytes) and ``frames`` [(virtual time, mask)]."""

    def __init__(self, io) -> None:
        self.io = io
        self.mask = bytes(8)
        self.frames: list[tuple[float, bytes]] = []

    def run(self):
        io = self.io
        while True:
            b = yield Read()
            if b != 0x42:
                continue  # junk outside a frame: ignored
            deadline = io.now + io.knobs.frame_timeout_ms / 1000.0
            mask = bytearray()
            while len(mask) < 8:
                b = yield Read(max(0.0, deadline - io.now))
                if b is None:
                    break
                mask.append(b)
            if len(mask) < 8:
                io.event("short_frame", bytes(mask))
                continue
            io.command()
            self.mask = bytes(mask)
            self.frames.append((io.now, self.mask))
            io.set_lit(mask_to_leds(self.mask))
            yield Delay(io.knobs.settle_ms / 1000.0)
            io.send(b"\x01")


def factory(io) -> MinirtiFirmware:
    return MinirtiFirmware(io)

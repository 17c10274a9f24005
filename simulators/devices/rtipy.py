"""Simulated RTIPy micro dome, repo ``BeebBenjamin/RTIPy`` (DEVICES.md §1.4), 9600 baud.

A command ends after 1 s of line silence (Arduino ``readString()``); the reply has no line
ending. LoLShield position (x, y), x 3–12, y 0–7, is rtiacq LED ``(y·10 + x − 3)`` for the
72 wired positions. The capture counter of ``C`` survives until the next reset.
"""

from __future__ import annotations

from simulators.devices._text import leading_int as to_int
from simulators.devices.engine import Delay, Read

BAUD = 9600
N_LEDS = 72
IDLE_S = 1.0  # Stream timeout, ArduinoCore-avr default
IR_CODE_S = 2 * (2000 + 27850 + 390 + 1580 + 410 + 3580 + 400 + 63200) / 1e6


def led_index(x: int, y: int) -> int | None:
    if 3 <= x <= 12 and 0 <= y <= 7:
        i = y * 10 + (x - 3)
        return i if i < N_LEDS else None
    return None


class RtipyFirmware:
    """§1.4 sketch; state for tests: ``count`` (global capture counter), ``shots``."""

    def __init__(self, io) -> None:
        self.io = io
        self.count = 0
        self.shots: list[int] = []

    def run(self):
        io = self.io
        while True:
            b = yield Read()
            buf = bytearray([b])
            while True:
                b = yield Read(IDLE_S)
                if b is None:
                    break
                buf.append(b)
            text = buf.decode("latin-1")
            fields = text.split(",")
            io.command()
            reply = f"I received: {text} the instructionByte was: {fields[0]}"
            if fields[0] == "L":
                reply += "I should be lighting an LED right now!"
            io.send(reply)
            if fields[0] == "L":
                yield from self._light(3, 0, 60.0)
            elif fields[0] == "T" and len(fields) >= 4:
                x, y, s = (to_int(f) for f in fields[1:4])
                yield from self._light(x, y, max(0, s))
            elif fields[0] == "C" and len(fields) >= 8:
                yield from self._capture(*(to_int(f) for f in fields[1:8]))

    def _light(self, x: int, y: int, seconds: float):
        i = led_index(x, y)
        self.io.set_lit(() if i is None else (i,))
        yield Delay(seconds)
        self.io.set_lit(())

    def _capture(self, before, after, row0, row1, col0, col1, maximum):
        for a in range(row0, row1):
            for b in range(col0, col1):
                if self.count < maximum:
                    i = led_index(b, a)
                    self.io.set_lit(() if i is None else (i,))
                    yield Delay(before / 1000.0)
                    self.io.shutter(IR_CODE_S * 1000.0)
                    self.shots.append(-1 if i is None else i)
                    yield Delay(IR_CODE_S + after / 1000.0)
                    self.io.set_lit(())
                    self.count += 1


def factory(io) -> RtipyFirmware:
    return RtipyFirmware(io)

"""Simulated Elexol USB I/O 24R as RTI Acquire drives it (DEVICES.md §1.1), 38400 baud.

Three latched 8-bit ports A, B, C switch an LED matrix; ``?`` answers the identity line;
writes never answer. LED i of the map is lit when its B bit and its A-or-C bit are both set.
Not an Arduino: it does not reset when the port is opened.
"""

from __future__ import annotations

import re

from simulators.devices.engine import Read

BAUD = 38400
N_LEDS = 76


def nominal_map() -> list[tuple[int, int, int]]:
    """A 5 × 16 matrix map of 76 LEDs (our nominal layout: B bit = 0x08 << (i div 16))."""
    out = []
    for i in range(N_LEDS):
        col, row = i % 16, i // 16
        a = (1 << col) if col < 8 else 0
        c = (1 << (col - 8)) if col >= 8 else 0
        out.append((a, 0x08 << row, c))
    return out


def read_map(path: str, section: str = "Dome main") -> list[tuple[int, int, int]]:
    """Triples of one section of an RTI Acquire ``led-maps.txt`` (§1.1)."""
    current = None
    triples: list[tuple[int, int, int]] = []
    with open(path, encoding="utf-8") as fh:
        for line in fh:
            line = line.strip()
            m = re.fullmatch(r"\*\*\s*(.*?)\s*\*\*", line)
            if m:
                current = m.group(1)
                continue
            if current == section and line:
                vals = [int(v, 16) for v in re.split(r"[,\s]+", line) if v]
                triples.append((vals[0], vals[1], vals[2]))
    if not triples:
        raise ValueError(f"no section {section!r} in {path}")
    return triples


class ElexolFirmware:
    """§1.1; state for tests: ``ports`` {"A","B","C"} and ``directions``, ``map_entry``."""

    def __init__(self, io) -> None:
        self.io = io
        self.ports = {"A": 0, "B": 0, "C": 0}
        self.directions = {"A": 0xFF, "B": 0xFF, "C": 0xFF}
        self.map = read_map(io.knobs.led_map) if io.knobs.led_map else nominal_map()

    @property
    def map_entry(self) -> int | None:
        t = (self.ports["A"], self.ports["B"], self.ports["C"])
        return self.map.index(t) if t in self.map else None

    def _update(self) -> None:
        pa, pb, pc = self.ports["A"], self.ports["B"], self.ports["C"]
        lit = [i for i, (a, b, c) in enumerate(self.map)
               if (pb & b) and ((pa & a) or (pc & c))]
        self.io.set_lit(lit)

    def on_watchdog(self) -> None:
        """A (deliberately non-standard) watchdog clears the output latches."""
        self.ports = {"A": 0, "B": 0, "C": 0}

    def run(self):
        io = self.io
        while True:
            b = yield Read()
            k = chr(b)
            if k == "?":
                io.command()
                io.send(io.knobs.ident + "\r\n")
            elif k == "!":
                port = chr((yield Read()))
                mask = yield Read()
                io.command()
                if port in self.directions:
                    self.directions[port] = mask
            elif k in "ABC":
                value = yield Read()
                io.command()
                self.ports[k] = value
                self._update()
            elif k in "abc":
                io.command()
                io.send(bytes([self.ports[k.upper()]]))


def factory(io) -> ElexolFirmware:
    return ElexolFirmware(io)

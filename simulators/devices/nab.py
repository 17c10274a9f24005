"""Simulated "RTI v1.0" dome by Sjors H. Nab (DEVICES.md §1.3): ``<f,arg>`` frames, 9600 baud.

LED indices (rtiacq, 0-based): 0–63 the white 8 × 8 matrix (n = row·8 + column), 64 the UV
string. On reset every white LED switches on and the 13-line banner is printed.
"""

from __future__ import annotations

from simulators.devices._text import leading_int as atoi
from simulators.devices.engine import Delay, Read

BAUD = 9600
WHITE = frozenset(range(64))
UV = 64
SEP = "==================="
# The banner's command lines are our wording; §1.3 gives only their count (13 lines in all).
BANNER = [SEP, "RTI-Dome intialized", "Software Version: 1.0", SEP, "Commands:",
          "<0> All lights off", "<1> All lights on", "<2> UV on",
          "<3,n> Single LED n on", "<4,t> UVF photograph, t ms", "<5,t> RTI capture, t ms per LED",
          "<6> Shutter", SEP]
MAX_FRAME = 31


class NabFirmware:
    """§1.3 sketch; state for tests: ``white`` (set of lit white LEDs), ``uv`` (bool)."""

    def __init__(self, io) -> None:
        self.io = io
        self.white: set[int] = set()
        self.uv = False

    def _say(self, text: str) -> None:
        self.io.send(text + "\r\n")

    def _update(self) -> None:
        self.io.set_lit(set(self.white) | ({UV} if self.uv else set()))

    def _uv_off(self):
        self.uv = False
        self._update()
        self._say("<UV Turned off.>")

    def _uv_on(self) -> None:
        self.uv = True
        self._update()
        self._say("<UV Turned on.>")

    def _off_pair(self) -> None:
        self._uv_off()
        self.white = set()
        self._update()
        self._say("<All lights turned off.>")

    def _all_on(self) -> None:
        self._uv_off()
        self.white = set(WHITE)
        self._update()
        self._say("<All lights turned on.>")

    def _shutter(self):
        self.io.shutter(50)
        yield Delay(0.050)
        yield Delay(0.500)
        self._say("<Shutter triggered.>")

    def run(self):
        self._all_on()
        for line in BANNER:
            self._say(line)
        while True:
            b = yield Read()
            if b != ord("<"):
                continue
            buf = []
            while True:
                b = yield Read()
                if b == ord(">"):
                    break
                if len(buf) < MAX_FRAME:
                    buf.append(b)
                else:
                    buf[-1] = b
            fields = [atoi(f) for f in bytes(buf).decode("latin-1").split(",")[:5]]
            fields += [0] * (5 - len(fields))
            self.io.command()
            yield from self._execute(*fields)

    def _execute(self, f: int, a: int, *_rest: int):
        if f == 0:
            self._off_pair()
        elif f == 1:
            self._all_on()
        elif f == 2:
            self._off_pair()
            self._uv_on()
        elif f == 3:
            self._off_pair()
            row, col = int(a / 8), a - int(a / 8) * 8
            if 0 <= a < 64:
                self.white = {a}
                self._update()
            self._say(f"<Single LED turned on, number: {a}, row: {row}, column: {col}>")
        elif f == 6:
            yield from self._shutter()
        elif f == 4:
            self._say(SEP)
            self._say("<Initialising UVF photograph>")
            self._off_pair()
            self._off_pair()
            self._uv_on()
            yield from self._shutter()
            yield Delay(a / 1000.0)
            self._uv_off()
            self._all_on()
            self._say("<UVF Photograph taken>")
            self._say(SEP)
        elif f == 5:
            self._off_pair()
            self._say(SEP)
            self._say("<RTI Capture Initialised>")
            total_s = 64 * (550 + a) // 1000
            self._say(f"<Time to completion: {total_s // 60} minutes and {total_s % 60} seconds>")
            for row in range(8):
                self._say(f"<Completion: {12 * row}%>")
                for col in range(8):
                    self.white = {row * 8 + col}
                    self._update()
                    yield from self._shutter()
                    yield Delay(a / 1000.0)
                    self.white = set()
                    self._update()
            self._all_on()
            self._say("<RTI Capture Completed>")
            self._say(SEP)
        else:
            self._say(f"<INCORRECT FUNCTION CALL: {f}>")


def factory(io) -> NabFirmware:
    return NabFirmware(io)

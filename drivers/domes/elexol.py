"""Driver for RTI Acquire domes on an Elexol USB I/O 24R (DEVICES.md §1.1), 38400 baud.

Open, wait 1 s, flush, ``?`` must answer the expected identity line, ports A–C made
outputs with ``!A<00>`` …; an LED is one triple of port bytes written as ``A a B b C c``.
Writes have no reply, so the driver reads the three ports back (``a``, ``b``, ``c``) to
know the triple arrived.
"""

from __future__ import annotations

import re
from pathlib import Path

from drivers.domes.base import DomeDriver, DomeIdentity
from drivers.errors import DeviceTimeout, ProtocolError
from rtiacq.core.errors import DeviceError, FormatError

N_NOMINAL = 76


def nominal_led_map() -> list[tuple[int, int, int]]:
    """76 triples of the documented 5 × 16 matrix (one B bit, one A-or-C bit), our order."""
    out = []
    for i in range(N_NOMINAL):
        row, col = divmod(i, 16)
        out.append(((1 << col) if col < 8 else 0, 0x08 << row, (1 << (col - 8)) if col >= 8 else 0))
    return out


def read_led_map(path: str | Path, *, section: str = "Dome main") -> list[tuple[int, int, int]]:
    """The triples of one ``** section **`` of an RTI Acquire ``led-maps.txt``, in order."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise FormatError(f"cannot read the LED map ({exc.strerror})", path=path) from None
    current = None
    out: list[tuple[int, int, int]] = []
    for n, line in enumerate(lines, 1):
        text = line.strip()
        head = re.fullmatch(r"\*\*\s*(.*?)\s*\*\*", text)
        if head:
            current = head.group(1)
        elif text and current == section:
            parts = [p for p in re.split(r"[,\s]+", text) if p]
            try:
                vals = [int(p, 16) for p in parts]
            except ValueError:
                vals = []
            if len(vals) != 3 or not all(0 <= v <= 255 for v in vals):
                raise FormatError("an LED line needs three hex bytes (A, B, C)", path=path, line=n)
            out.append((vals[0], vals[1], vals[2]))
    if not out:
        raise FormatError(f"no section '** {section} **' with LEDs", path=path,
                          hint="sections are headed '** name **'")
    return out


class ElexolDriver(DomeDriver):
    """Elexol USB I/O 24R behind an RTI Acquire LED matrix."""

    MODEL = "elexol"
    BAUDRATE = 38400
    LED_COUNT = N_NOMINAL
    TIMEOUT_S = 0.5
    OPEN_WAIT_S = 1.0
    HOP_S = 3.5

    def __init__(self, url: str, *, led_map: str | Path | None = None, section: str = "Dome main",
                 ident: str = "USB I/O 24R1", **kw) -> None:
        super().__init__(url, **kw)
        self.map = read_led_map(led_map, section=section) if led_map else nominal_led_map()
        self.ident = ident
        self.LED_COUNT = len(self.map)
        self._triple = (0, 0, 0)

    def _handshake(self) -> DomeIdentity:
        ident = self._identify()
        self.transport.write(b"!A\x00!B\x00!C\x00")  # ports A, B, C all outputs
        return ident

    def _identify(self) -> DomeIdentity:
        t = self.transport
        t.sleep(self.OPEN_WAIT_S)
        t.flush_input()
        reply = b""
        for _ in range(8):  # bytes lost after a reset: try again
            t.write(b"?")
            try:
                reply = t.read_until(b"\r\n", self.TIMEOUT_S, what="identify reply")
                break
            except DeviceTimeout:
                t.flush_input()
        else:
            raise self._error(DeviceTimeout, "no answer to the identify byte '?'",
                              hint="is this an Elexol USB I/O 24 board at 38400 baud?")
        text = reply.decode("latin-1").strip()
        if text != self.ident:
            raise self._error(DeviceError, f"identify answered {text!r}, expected {self.ident!r}",
                              hint="another board variant: pass ident=... if it is compatible")
        return DomeIdentity(model="elexol", firmware=text, led_count=len(self.map),
                            bands=("WHITE",), evidence=f"? → {text}", confidence="certain")

    def _write_triple(self, triple: tuple[int, int, int]) -> None:
        a, b, c = triple
        t = self.transport
        t.flush_input()
        t.write(bytes([0x41, a, 0x42, b, 0x43, c]))
        t.write(b"abc")
        back = tuple(t.read_exact(3, self.TIMEOUT_S, what="port read-back"))
        if back != tuple(triple):
            raise self._error(ProtocolError, f"ports read back {back}, wrote {tuple(triple)}")
        self._triple = tuple(triple)

    def _led_on(self, index: int, level: int, on_time_s: float | None) -> None:
        self._write_triple(self.map[index])

    def _all_off(self) -> None:
        self._write_triple((0, 0, 0))

    def keep_alive(self) -> None:
        """Re-send the current triple (RTI Acquire hops after 3.5 s without a light action)."""
        self._guarded(self._write_triple, self._triple)

"""pyserial handler for ``rtisim://<model>[?key=value&...]`` (DEVICES.md §2a, §4).

URL grammar: ``rtisim://`` then one of ``rtiacq``, ``elexol``, ``gwu``, ``nab``, ``rtipy``,
``minirti``, then optional knobs (``rtisim://nab?boot_loss=5&latency_ms=20``). An unknown
model, key or malformed value raises ``ValueError`` at open.

The port's ``timeout`` / ``write_timeout`` are in seconds of the port's ``clock`` (virtual
time); ``port.clock`` is made from ``time_scale`` at open unless a clock object with
``now()`` and ``sleep(s)`` was set before. ``port.advance(s)`` moves a manual clock.
``port.sim`` is the running :class:`~simulators.devices.engine.Engine` (LED state, events,
``sim.firmware`` with the model's registers), kept across close/open like a real device.
"""

from __future__ import annotations

import serial
from serial.serialutil import PortNotOpenError, SerialBase, SerialException

from simulators.devices import make_engine, parse_url
from simulators.devices.clock import clock_for_scale, wait_until
from simulators.devices.engine import INF, Vanished


class Serial(SerialBase):
    """An in-process simulated dome controller."""

    def __init__(self, *args, **kwargs) -> None:
        self.clock = None
        self._sim = None
        self.knobs = None
        super().__init__(*args, **kwargs)

    # ------------------------------------------------------------------ setup
    def from_url(self, url: str):
        return parse_url(url)

    def open(self) -> None:
        if self._port is None:
            raise SerialException("Port must be configured before it can be used.")
        if self.is_open:
            raise SerialException("Port is already open.")
        knobs = self.from_url(self.portstr)
        if self._sim is None or self.knobs != knobs:
            self.knobs = knobs
            self._sim = make_engine(knobs)
        if self.clock is None:
            self.clock = clock_for_scale(knobs.time_scale)
        self._sim.host_baudrate = int(self._baudrate)
        try:
            self._sim.on_open(self.clock.now())
        except Vanished:
            raise SerialException(f"could not open port {self.portstr}: the simulated "
                                  f"{knobs.model} controller is unplugged") from None
        self.is_open = True

    def close(self) -> None:
        self.is_open = False

    def _reconfigure_port(self) -> None:
        if self._sim is not None:
            self._sim.host_baudrate = int(self._baudrate)

    def advance(self, seconds: float) -> None:
        """Move the virtual clock (manual clock) and run the device up to then."""
        adv = getattr(self.clock, "advance", None)
        if adv is None:
            raise ValueError("advance() needs the manual clock (time_scale=0)")
        adv(seconds)
        if self._sim is not None:
            self._sim.run_until(self.clock.now())

    @property
    def sim(self):
        """The simulated device, run up to the clock's present time."""
        if self._sim is not None and self.clock is not None and not self._sim.vanished:
            self._sim.run_until(self.clock.now())
        return self._sim

    @property
    def lit(self) -> frozenset[int]:
        """LEDs lit at the clock's present time (0-based rtiacq indices)."""
        sim = self.sim
        return frozenset() if sim is None else sim.lit

    # -------------------------------------------------------------- data path
    def _check(self):
        if not self.is_open:
            raise PortNotOpenError()
        if self._sim.vanished:
            raise SerialException(f"device reports readiness to read but returned no data "
                                  f"(simulated {self.knobs.model} unplugged)")

    @property
    def in_waiting(self) -> int:
        self._check()
        self._sim.run_until(self.clock.now())
        return self._sim.host_waiting()

    def read(self, size: int = 1) -> bytes:
        self._check()
        deadline = INF if self._timeout is None else self.clock.now() + self._timeout
        buf = bytearray()
        while len(buf) < size:
            self._sim.run_until(self.clock.now())
            self._check()
            buf += self._sim.host_take(size - len(buf))
            if len(buf) >= size or self.clock.now() >= deadline:
                break
            if not self._wait(deadline, size - len(buf)):
                break
        return bytes(buf)

    def read_until(self, expected: bytes = b"\n", size: int | None = None) -> bytes:
        """As pyserial's, on the port's clock, waking once per reply rather than per byte."""
        self._check()
        deadline = INF if self._timeout is None else self.clock.now() + self._timeout
        buf = bytearray()
        while True:
            self._sim.run_until(self.clock.now())
            self._check()
            while size is None or len(buf) < size:
                b = self._sim.host_take(1)
                if not b:
                    break
                buf += b
                if buf.endswith(expected):
                    return bytes(buf)
            if (size is not None and len(buf) >= size) or self.clock.now() >= deadline:
                return bytes(buf)
            need = self._bytes_to(bytes(buf), expected)
            if size is not None:
                need = min(need, size - len(buf))
            if not self._wait(deadline, need):
                return bytes(buf)

    def _bytes_to(self, buf: bytes, expected: bytes) -> int:
        """Queued bytes until ``expected`` completes; a large number when it is not queued."""
        data = bytearray(buf[-(len(expected) - 1):] if len(expected) > 1 else b"")
        for k, (_, b) in enumerate(self._sim.outbound, 1):
            data.append(b)
            if data.endswith(expected):
                return k
        return 1 << 30

    def _wait(self, deadline: float, need: int) -> bool:
        """Sleep until the ``need``-th queued byte is available (its time is fixed once
        queued), else until the next device event; never past ``deadline``. False when
        nothing can ever arrive and there is no deadline."""
        out = self._sim.outbound
        t_next = out[need - 1][0] if len(out) >= need else self._sim.next_event_time()
        t_next = min(t_next, deadline)
        if t_next == INF:
            return False
        wait_until(self.clock, t_next)
        return True

    def write(self, data) -> int:
        self._check()
        data = bytes(data)
        self._sim.run_until(self.clock.now())
        try:
            self._sim.host_write(data)
        except Vanished:
            raise SerialException("write failed: simulated controller unplugged") from None
        return len(data)

    def reset_input_buffer(self) -> None:
        self._check()
        self._sim.run_until(self.clock.now())
        self._sim.host_take(1 << 30)

    def reset_output_buffer(self) -> None:
        self._check()

    @property
    def out_waiting(self) -> int:
        return 0

    def _update_break_state(self) -> None:
        pass

    def _update_rts_state(self) -> None:
        pass

    def _update_dtr_state(self) -> None:
        pass

    @property
    def cts(self) -> bool:
        return True

    @property
    def dsr(self) -> bool:
        return True

    @property
    def ri(self) -> bool:
        return False

    @property
    def cd(self) -> bool:
        return True


__all__ = ["Serial", "serial"]

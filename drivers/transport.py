"""One serial line to one device: open by URL, lock, flush, write, read with timeouts.

Every URL pyserial knows works (real ports, ``socket://``, ``loop://``, ``spy://``) plus
``rtisim://`` once ``simulators`` is imported. Sleeps and timeouts come from the port's
``clock`` attribute when it has one (simulated ports run on virtual time), else the wall
clock. Every failure is a typed :class:`~rtiacq.core.errors.DeviceError` naming the device
and the port.
"""

from __future__ import annotations

import threading

import serial

from drivers.clock import SYSTEM_CLOCK
from drivers.errors import DeviceLost, DeviceTimeout

INF = float("inf")


class Transport:
    """A serial line opened through ``serial.serial_for_url``.

    Parameters
    ----------
    url : str
        Port name or pyserial URL.
    baudrate : int
        Line rate.
    device : str
        Device name used in error messages.
    dtr, rts : bool or None
        Modem-line states set *before* opening (``do_not_open=True``); None leaves
        pyserial's default (asserted).
    record : bool
        Keep a transcript ``[(direction, bytes)]`` with direction ``"out"`` or ``"in"``.
    """

    def __init__(self, url: str, *, baudrate: int, device: str, dtr: bool | None = None,
                 rts: bool | None = None, record: bool = False) -> None:
        self.url = url
        self.baudrate = int(baudrate)
        self.device = device
        self.dtr = dtr
        self.rts = rts
        self.port = None
        self.lock = threading.RLock()
        self.transcript: list[tuple[str, bytes]] | None = [] if record else None

    # ------------------------------------------------------------ lifecycle
    @property
    def clock(self):
        return getattr(self.port, "clock", None) or SYSTEM_CLOCK

    @property
    def is_open(self) -> bool:
        return self.port is not None and self.port.is_open

    def open(self) -> None:
        """Open (or reopen) the port; ``DeviceLost`` if it cannot be opened."""
        with self.lock:
            try:
                if self.port is None:
                    self.port = serial.serial_for_url(self.url, do_not_open=True)
                if self.port.is_open:
                    return
                self.port.baudrate = self.baudrate
                if self.dtr is not None:
                    self.port.dtr = self.dtr
                if self.rts is not None:
                    self.port.rts = self.rts
                self.port.timeout = 0
                self.port.open()
            except ValueError as exc:
                raise DeviceLost(f"bad port URL: {exc}", device=self.device, port=self.url,
                                 hint="use a port name, socket://host:port, loop:// or "
                                      "rtisim://<model>") from None
            except (serial.SerialException, OSError) as exc:
                raise DeviceLost(f"cannot open the port ({exc})", device=self.device,
                                 port=self.url, hint="is it plugged in and not in use?") from None

    def close(self) -> None:
        with self.lock:
            if self.port is not None:
                try:
                    self.port.close()
                except (serial.SerialException, OSError):
                    pass

    def reopen(self, *, within_s: float = 5.0, pause_s: float = 0.25) -> None:
        """Close, then try to open again until ``within_s`` (port clock) has passed."""
        with self.lock:
            self.close()
            deadline = self.clock.now() + within_s
            while True:
                try:
                    self.open()
                    return
                except DeviceLost:
                    if self.clock.now() >= deadline:
                        raise DeviceLost(f"device gone and not back within {within_s:g} s",
                                         device=self.device, port=self.url,
                                         hint="check the cable and power") from None
                    self.clock.sleep(pause_s)

    def set_baudrate(self, baudrate: int) -> None:
        """Change the line rate of the open port (no close, so no reset on open)."""
        self.baudrate = int(baudrate)
        if self.port is not None:
            self.port.baudrate = self.baudrate

    def sleep(self, seconds: float) -> None:
        self.clock.sleep(seconds)

    # ------------------------------------------------------------ data path
    def _lost(self, exc: Exception) -> DeviceLost:
        return DeviceLost(f"port lost ({exc})", device=self.device, port=self.url,
                          hint="reconnect the device")

    def write(self, data: bytes) -> None:
        with self.lock:
            self._record("out", bytes(data))
            try:
                self.port.write(data)
            except (serial.SerialException, OSError) as exc:
                raise self._lost(exc) from None

    def flush_input(self) -> None:
        """Discard whatever has arrived and not been read."""
        with self.lock:
            try:
                n = self.port.in_waiting
                if n:
                    self._record("in", self.port.read(n))
                self.port.reset_input_buffer()
            except (serial.SerialException, OSError) as exc:
                raise self._lost(exc) from None

    def _record(self, direction: str, data: bytes) -> None:
        """Append to the transcript, merging consecutive chunks of one direction."""
        if self.transcript is None or not data:
            return
        if self.transcript and self.transcript[-1][0] == direction:
            self.transcript[-1] = (direction, self.transcript[-1][1] + bytes(data))
        else:
            self.transcript.append((direction, bytes(data)))

    def _timed_read(self, timeout_s: float, read) -> bytes:
        """``read()`` of the port under the lock with the port timeout at ``timeout_s``;
        what comes back is recorded, a failing port is :class:`DeviceLost`."""
        with self.lock:
            try:
                self.port.timeout = max(0.0, timeout_s)
                data = read()
            except (serial.SerialException, OSError) as exc:
                raise self._lost(exc) from None
            self._record("in", data)
            return data

    def read(self, size: int, timeout_s: float) -> bytes:
        """Up to ``size`` bytes within ``timeout_s``; may return fewer."""
        return self._timed_read(timeout_s, lambda: self.port.read(size))

    def read_exact(self, size: int, timeout_s: float, *, what: str = "reply") -> bytes:
        """Exactly ``size`` bytes or :class:`DeviceTimeout`."""
        clock = self.clock
        deadline = clock.now() + timeout_s
        buf = bytearray()
        while len(buf) < size:
            left = deadline - clock.now()
            if left <= 0:
                break
            buf += self.read(size - len(buf), left)
        if len(buf) < size:
            raise DeviceTimeout(f"no complete {what} within {timeout_s:g} s "
                                f"(got {bytes(buf)!r})", device=self.device, port=self.url)
        return bytes(buf)

    def read_until(self, terminator: bytes, timeout_s: float, *, what: str = "reply",
                   max_bytes: int = 4096) -> bytes:
        """Bytes up to and including ``terminator``, or :class:`DeviceTimeout`."""
        data = self._timed_read(timeout_s, lambda: self.port.read_until(terminator, max_bytes))
        if not data.endswith(terminator):
            raise DeviceTimeout(f"no complete {what} within {timeout_s:g} s "
                                f"(got {data!r})", device=self.device, port=self.url)
        return data

    def listen(self, *, min_s: float, quiet_s: float, max_s: float) -> bytes:
        """Collect bytes for at least ``min_s``, then until ``quiet_s`` of silence, ≤ ``max_s``."""
        clock = self.clock
        t0 = clock.now()
        last = t0
        buf = bytearray()
        while True:
            now = clock.now()
            end = max(t0 + min_s, last + quiet_s)
            end = min(end, t0 + max_s)
            if now >= end:
                return bytes(buf)
            chunk = self.read(256, min(end - now, 0.05))
            if chunk:
                buf += chunk
                last = clock.now()

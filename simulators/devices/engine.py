"""Discrete-event engine that runs one simulated dome firmware against a host.

The firmware is a generator (one per controller module, e.g. :mod:`simulators.devices.nab`) that yields
:class:`Delay` and :class:`Read` requests, like an Arduino sketch calling ``delay()`` and
``Serial.read()``. The engine moves bytes over a modelled wire (10 bit times per byte at the
device's baud), applies the fault knobs of DEVICES.md §2a and runs the firmware lazily up to
the time the host looks, so a virtual clock can jump over long sequences.
"""

from __future__ import annotations

import random
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace

from simulators.devices.knobs import Knobs
from simulators.devices.lightbus import BUS, LightBus

INF = float("inf")
RX_BUFFER = 64  # the Arduino receive buffer (DEVICES.md §1.3, size unconfirmed)


@dataclass(frozen=True)
class Delay:
    """Firmware request: block for ``seconds`` (virtual); input keeps queueing."""

    seconds: float


@dataclass(frozen=True)
class Read:
    """Firmware request: next received byte (int), or ``None`` after ``timeout`` seconds."""

    timeout: float | None = None


class Vanished(Exception):
    """The simulated controller is unplugged (``vanish_after``)."""


class Engine:
    """One simulated controller: wire, faults, firmware, LED state and event log.

    Parameters
    ----------
    firmware_factory : callable
        ``factory(io) -> firmware object`` with a ``run()`` generator; called at every reset.
    knobs : Knobs
        §2a knobs.
    baudrate : int
        The device's line rate; sets the wire time per byte.
    """

    def __init__(self, firmware_factory: Callable, knobs: Knobs, *, baudrate: int,
                 resets_on_open: bool = True, ignores_line_rate: bool = False,
                 bus: LightBus | None = None) -> None:
        self.factory = firmware_factory
        self.knobs = knobs
        self.baudrate = int(baudrate)
        self.byte_s = 10.0 / self.baudrate
        self.resets_on_open = resets_on_open
        self.ignores_line_rate = ignores_line_rate
        self.bus = BUS if bus is None else bus
        self.host_baudrate: int | None = None
        self.now = 0.0
        self.lit: frozenset[int] = frozenset()
        self.commanded: frozenset[int] = frozenset()
        self.events: list[tuple[float, str, object]] = []
        self.firmware = None
        self.powered = False
        self.vanished_at: float | None = None
        self.resets = 0
        self._rng = random.Random(knobs.seed)
        self._gen = None
        # tests may restrict drop/garble to one direction ("to_device", "to_host")
        self.fault_directions = frozenset({"to_device", "to_host"})
        self._oneshot_vanish: tuple[int, float] | None = None

    # ------------------------------------------------------------------ power
    def reset(self, t: float) -> None:
        """Power-on / reset at virtual time ``t``: state lost, boot starts."""
        self.now = max(self.now, t)
        self.resets += 1
        self.powered = True
        self.vanished_at = None
        self.inbound: deque[tuple[float, int]] = deque()
        self.outbound: deque[tuple[float, int]] = deque()
        self.rx: deque[int] = deque()
        self._host_tx_free = self.now
        self._dev_tx_free = self.now
        self._count_in = self._count_out = 0
        self._replies = 0
        self._commands = 0
        self._boot_loss_left = self.knobs.boot_loss
        self._booted = False
        self._wd_time = INF
        self._set_lit(frozenset())
        self.firmware = self.factory(self)
        self._gen = self._boot()
        self._wake = INF
        self._waiting = None
        self.events.append((self.now, "reset", self.resets))
        self._resume(None)

    def _boot(self):
        yield Delay(self.knobs.boot_s)
        self._booted = True
        self._arm_watchdog()
        yield from self.firmware.run()

    def on_open(self, t: float) -> None:
        """The host opened the port: a reset unless the device keeps running."""
        if self.vanished_at is not None:
            back = self.knobs.back_after_ms / 1000.0
            if back <= 0 or t < self.vanished_at + back:
                raise Vanished("device not present")
            self.reset(t)
            return
        if self.resets_on_open or not self.powered:
            self.reset(t)
        else:
            self.run_until(t)

    def vanish(self) -> None:
        """Unplug now: LEDs lose power, the port raises until ``back_after_ms``."""
        self.vanished_at = self.now
        self.powered = False
        self._gen = None
        self._wake = INF
        self._wd_time = INF
        self.inbound.clear()
        self.outbound.clear()
        self._set_lit(frozenset())
        self.events.append((self.now, "vanish", None))

    def set_knobs(self, **changes) -> None:
        """Change knobs while running (a fault that starts mid-run, for tests)."""
        self.knobs = replace(self.knobs, **changes)

    def unplug_after(self, n_commands: int, *, back_after_ms: float = 0.0) -> None:
        """Vanish once, after ``n_commands`` more parsed commands (a test's unplug)."""
        self._oneshot_vanish = (self._commands + n_commands, back_after_ms)

    @property
    def commands(self) -> int:
        """Commands parsed since the last reset."""
        return self._commands

    @property
    def vanished(self) -> bool:
        return self.vanished_at is not None

    # ------------------------------------------------------------- firmware API
    def send(self, data: bytes | str) -> None:
        """Firmware output; latency applies when the line was idle (a new reply)."""
        if isinstance(data, str):
            data = data.encode("latin-1")
        if not data or not self.powered:
            return
        start = max(self.now, self._dev_tx_free)
        if self._dev_tx_free <= self.now:
            self._replies += 1
            extra = self.knobs.latency_ms
            if self.knobs.spike_every and self._replies % self.knobs.spike_every == 0:
                extra += self.knobs.latency_spike_ms
            start += extra / 1000.0
        t = start
        for b in data:
            t += self.byte_s
            self._count_out += 1
            b = self._fault(b, self._count_out, "to_host", t)
            if b is not None:
                self.outbound.append((t, self._to_host_rate(b)))
        self._dev_tx_free = t

    def command(self) -> None:
        """Firmware parsed one command: watchdog restarts, ``vanish_after`` counts."""
        self._commands += 1
        self._arm_watchdog()
        if self.knobs.vanish_after and self._commands >= self.knobs.vanish_after:
            self.vanish()
            raise Vanished("vanish_after reached")
        if self._oneshot_vanish is not None and self._commands >= self._oneshot_vanish[0]:
            back_ms = self._oneshot_vanish[1]
            self._oneshot_vanish = None
            self.set_knobs(back_after_ms=back_ms)
            self.vanish()
            raise Vanished("unplugged")

    def set_lit(self, indices: Iterable[int]) -> None:
        """Firmware switched LEDs (0-based rtiacq indices); dead LEDs stay dark."""
        self._set_lit(frozenset(indices))

    def event(self, kind: str, data: object = None) -> None:
        self.events.append((self.now, kind, data))

    def shutter(self, ms: float) -> None:
        self.events.append((self.now, "shutter", ms))
        self.bus.shutter(self, self.now, ms)

    def _set_lit(self, commanded: frozenset[int]) -> None:
        lit = frozenset(i for i in commanded if i not in self.knobs.dead_led)
        self.commanded = commanded
        if lit != self.lit:
            self.lit = lit
            self.events.append((self.now, "lit", tuple(sorted(lit))))
            self.bus.publish(self, lit)

    # ---------------------------------------------------------------- host API
    def host_write(self, data: bytes) -> None:
        """Bytes leave the host at ``self.now``; each arrives one byte time later."""
        if self.vanished:
            raise Vanished("device not present")
        t = max(self.now, self._host_tx_free)
        for b in data:
            t += self.byte_s
            self.inbound.append((t, b))
        self._host_tx_free = t

    def host_take(self, size: int) -> bytes:
        """Up to ``size`` bytes that have reached the host by ``self.now``."""
        out = bytearray()
        while self.outbound and len(out) < size and self.outbound[0][0] <= self.now:
            out.append(self.outbound.popleft()[1])
        return bytes(out)

    def host_waiting(self) -> int:
        return sum(1 for t, _ in self.outbound if t <= self.now)

    def next_event_time(self) -> float:
        t = min(self._wake, self._wd_time)
        if self.inbound:
            t = min(t, self.inbound[0][0])
        if self.outbound:
            t = min(t, self.outbound[0][0])
        return t

    def run_until(self, t_end: float) -> None:
        """Process every wire arrival, firmware wake-up and watchdog up to ``t_end``."""
        while self.powered:
            t_in = self.inbound[0][0] if self.inbound else INF
            t = min(t_in, self._wake, self._wd_time)
            if t > t_end:
                break
            self.now = max(self.now, t)
            try:
                if t == t_in:
                    self._arrive(self.inbound.popleft()[1])
                elif t == self._wake:
                    self._wake = INF
                    self._resume(None)
                else:
                    self._watchdog_trip()
            except Vanished:
                break
        self.now = max(self.now, t_end)

    # -------------------------------------------------------------- internals
    def _arrive(self, b: int) -> None:
        self._count_in += 1
        if not self._booted:
            return
        if self._boot_loss_left > 0:
            self._boot_loss_left -= 1
            return
        b = self._fault(b, self._count_in, "to_device", self.now)
        if b is None:
            return
        b = self._to_device_rate(b)
        if self._waiting == "read":
            self._waiting = None
            self._wake = INF
            self._resume(b)
        elif len(self.rx) < RX_BUFFER:
            self.rx.append(b)

    def _resume(self, value) -> None:
        gen = self._gen
        if gen is None:
            return
        try:
            req = gen.send(value)
            while True:
                if isinstance(req, Delay):
                    self._waiting = "delay"
                    self._wake = self.now + max(0.0, req.seconds)
                    return
                if self.rx:
                    req = gen.send(self.rx.popleft())
                    continue
                self._waiting = "read"
                self._wake = INF if req.timeout is None else self.now + max(0.0, req.timeout)
                return
        except StopIteration:
            self._gen = None
            self._wake = INF

    def _arm_watchdog(self) -> None:
        wd = self.knobs.watchdog_ms / 1000.0
        if wd > 0 and not getattr(self.firmware, "OWN_WATCHDOG", False):
            self._wd_time = self.now + wd

    def _watchdog_trip(self) -> None:
        self._wd_time = INF
        self.events.append((self.now, "watchdog", None))
        self._set_lit(frozenset())
        hook = getattr(self.firmware, "on_watchdog", None)
        if hook is not None:
            hook()

    def _fault(self, b: int, count: int, direction: str, t: float) -> int | None:
        """Byte number ``count`` going ``direction`` after ``drop_every`` / ``garble_every``:
        None when dropped, else the (possibly garbled) byte."""
        if direction not in self.fault_directions:
            return b
        knobs = self.knobs
        if knobs.drop_every and count % knobs.drop_every == 0:
            self.events.append((t, "drop", direction))
            return None
        if knobs.garble_every and count % knobs.garble_every == 0:
            self.events.append((t, "garble", direction))
            return self._garble(b)
        return b

    def _garble(self, b: int) -> int:
        return (b + self._rng.randrange(1, 256)) % 256

    def _to_device_rate(self, b: int) -> int:
        host = self.host_baudrate
        if host is None or self.ignores_line_rate or host == self.baudrate:
            return b
        return 0x00 if host < self.baudrate else 0x80 | self._rng.randrange(128)

    def _to_host_rate(self, b: int) -> int:
        host = self.host_baudrate
        if host is None or self.ignores_line_rate or host == self.baudrate:
            return b
        return 0x00 if self.baudrate < host else 0x80 | self._rng.randrange(128)

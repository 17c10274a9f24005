"""Clocks for the device simulators (DEVICES.md §2a ``time_scale``).

A clock has ``now()`` (seconds, virtual) and ``sleep(seconds)`` (virtual seconds). Drivers
take their sleeps and timeouts from the port's ``clock`` attribute, so the same virtual time
drives both sides.
"""

from __future__ import annotations

import threading
import time


class ScaledClock:
    """Virtual time running ``scale`` virtual seconds per wall-clock second (scale > 0)."""

    def __init__(self, scale: float = 1.0) -> None:
        if scale <= 0:
            raise ValueError("ScaledClock needs scale > 0; use ManualClock for 0")
        self.scale = float(scale)
        self._wall0 = time.perf_counter()

    def now(self) -> float:
        return (time.perf_counter() - self._wall0) * self.scale

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            time.sleep(seconds / self.scale)

    def wait_until(self, t: float) -> None:
        self.sleep(t - self.now())


class ManualClock:
    """Virtual time that moves only through ``advance`` / ``sleep`` (``time_scale=0``).

    Sleeping on this clock *is* advancing it: nothing else runs while a driver waits, so a
    15-minute firmware sequence passes in no wall time at all. The simulated port's blocking
    reads sleep on it too, jumping straight to the next event.
    """

    def __init__(self, start: float = 0.0) -> None:
        self._t = float(start)
        self._lock = threading.Lock()

    def now(self) -> float:
        return self._t

    def advance(self, seconds: float) -> None:
        if seconds < 0:
            raise ValueError("cannot advance a clock backwards")
        with self._lock:
            self._t += seconds

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            self.advance(seconds)

    def wait_until(self, t: float) -> None:
        with self._lock:
            if t > self._t:
                self._t = t


def clock_for_scale(scale: float):
    """A :class:`ManualClock` for 0, else a :class:`ScaledClock`."""
    return ManualClock() if scale == 0 else ScaledClock(scale)


def wait_until(clock, t: float) -> None:
    """Wait on any clock (``wait_until`` when it has one, else ``sleep``)."""
    fn = getattr(clock, "wait_until", None)
    if fn is not None:
        fn(t)
    else:
        clock.sleep(max(0.0, t - clock.now()))

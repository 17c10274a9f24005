"""Which simulated LEDs are lit right now: the link from a simulated dome to the camera.

A simulated dome publishes its lit set (0-based rtiacq LED indices, dead LEDs already
removed) here; the simulated camera asks it which light to render (a dead or unlit LED
gives a dark frame).
"""

from __future__ import annotations

import threading


class LightBus:
    """The last published lit set and shutter pulses of the simulated domes."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._last: frozenset[int] = frozenset()
        self.shutters: list[tuple[float, float]] = []

    def publish(self, source: object, lit: frozenset[int]) -> None:
        with self._lock:
            self._last = frozenset(lit)

    def lit(self) -> frozenset[int]:
        """The LEDs lit by the dome that changed last (empty when none)."""
        with self._lock:
            return self._last

    def shutter(self, source: object, t: float, ms: float) -> None:
        with self._lock:
            self.shutters.append((t, ms))


BUS = LightBus()

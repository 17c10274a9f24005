"""The wall clock drivers use when a port brings no ``clock`` of its own (DEVICES.md §2a)."""

from __future__ import annotations

import time


class SystemClock:
    """``now()`` in seconds (monotonic) and ``sleep(seconds)``."""

    def now(self) -> float:
        return time.monotonic()

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            time.sleep(seconds)


SYSTEM_CLOCK = SystemClock()

"""The dome controller's own shutter output as a camera trigger (DEVICES.md §3b)."""

from __future__ import annotations

from drivers.errors import Unsupported


class DomeShutter:
    """Fire the camera through a connected dome driver's shutter output."""

    def __init__(self, dome) -> None:
        if not getattr(dome, "HAS_SHUTTER", False):
            raise Unsupported("this dome has no host-fired shutter output", device=dome.MODEL,
                              port=dome.url, hint="use a serial-line or PTP trigger")
        self.dome = dome

    def fire(self, *, pulse_s: float = 0.05, bulb_s: float | None = None) -> None:
        """One pulse of ``pulse_s`` (or ``bulb_s``) seconds; returns when it has ended."""
        self.dome.shutter(1000.0 * (pulse_s if bulb_s is None else bulb_s))

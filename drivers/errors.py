"""Typed device errors; each names the device, the port and what happened."""

from __future__ import annotations

from rtiacq.core.errors import DeviceError


class DeviceLost(DeviceError):
    """The port went away (unplugged, closed by the OS) or cannot be opened."""


class DeviceTimeout(DeviceError):
    """No (complete) reply within the protocol's time."""


class ProtocolError(DeviceError):
    """A reply that does not follow the protocol (garbled, wrong device, error reply)."""


class LedFault(DeviceError):
    """The controller reports an LED that does not light (§2 ``ERR 9``)."""

    def __init__(self, message: str, *, led: int, device: str | None = None,
                 port: str | None = None, hint: str | None = None) -> None:
        self.led = led
        super().__init__(message, device=device, port=port, hint=hint)


class Unsupported(DeviceError):
    """The device cannot express what was asked (e.g. RTIPy has no "on until told")."""

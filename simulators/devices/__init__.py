"""The six simulated dome controllers, written from DEVICES.md (never from ``drivers``)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from simulators.devices import elexol, gwu, minirti, nab, rtiacq_ref, rtipy
from simulators.devices.engine import Engine
from simulators.devices.knobs import MODELS, Knobs, default_knobs, parse_url


@dataclass(frozen=True)
class ModelSpec:
    """How one controller sits on the wire."""

    factory: Callable
    baudrate: int
    resets_on_open: bool
    ignores_line_rate: bool


SPECS: dict[str, ModelSpec] = {
    "rtiacq": ModelSpec(rtiacq_ref.factory, rtiacq_ref.BAUD, True, True),  # USB CDC
    "elexol": ModelSpec(elexol.factory, elexol.BAUD, False, True),  # USB chip, not an Arduino
    "gwu": ModelSpec(gwu.factory, gwu.BAUD, True, False),
    "nab": ModelSpec(nab.factory, nab.BAUD, True, False),
    "rtipy": ModelSpec(rtipy.factory, rtipy.BAUD, True, False),
    "minirti": ModelSpec(minirti.factory, minirti.BAUD, True, False),
}


def make_engine(knobs: Knobs) -> Engine:
    """A powered-off :class:`Engine` for ``knobs.model``."""
    spec = SPECS[knobs.model]
    return Engine(spec.factory, knobs, baudrate=spec.baudrate,
                  resets_on_open=spec.resets_on_open, ignores_line_rate=spec.ignores_line_rate)


__all__ = ["MODELS", "SPECS", "Engine", "Knobs", "default_knobs", "make_engine", "parse_url"]

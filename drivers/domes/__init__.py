"""Dome drivers, one module per controller, one interface (:class:`DomeDriver`)."""

from __future__ import annotations

import importlib

from drivers.domes.base import DomeDriver, DomeIdentity

# model name → (module, class)
DRIVERS = {
    "rtiacq": ("drivers.domes.rtiacq", "RtiacqDriver"),
    "elexol": ("drivers.domes.elexol", "ElexolDriver"),
    "gwu": ("drivers.domes.gwu", "GwuDriver"),
    "nab": ("drivers.domes.nab", "NabDriver"),
    "rtipy": ("drivers.domes.rtipy", "RtipyDriver"),
    "minirti": ("drivers.domes.minirti", "MinirtiDriver"),
}


def driver_class(model: str) -> type[DomeDriver]:
    """The driver class for ``model`` (one of :data:`DRIVERS`)."""
    try:
        module, name = DRIVERS[model]
    except KeyError:
        raise ValueError(f"unknown dome model {model!r}; known: {', '.join(DRIVERS)}") from None
    return getattr(importlib.import_module(module), name)


def open_dome(url: str, model: str, **kw) -> DomeDriver:
    """Construct and connect the ``model`` driver on ``url``."""
    drv = driver_class(model)(url, **kw)
    drv.connect()
    return drv


__all__ = ["DRIVERS", "DomeDriver", "DomeIdentity", "driver_class", "open_dome"]

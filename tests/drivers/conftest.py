"""Fixtures for the driver tests: simulated domes on a virtual clock."""

from __future__ import annotations

import pytest

import simulators  # noqa: F401  (registers rtisim://)
from drivers import safety
from drivers.domes import DRIVERS, driver_class

MODELS = tuple(DRIVERS)


def sim_url(model: str, **knobs) -> str:
    """``rtisim://model?time_scale=0&...``: manual clock, so long waits cost no wall time."""
    knobs.setdefault("time_scale", 0)
    query = "&".join(f"{k}={','.join(map(str, v)) if isinstance(v, (list, tuple)) else v}"
                     for k, v in knobs.items())
    return f"rtisim://{model}?{query}"


@pytest.fixture
def open_driver():
    """``open_driver(model, connect=True, **knobs)`` → driver on its simulator; closed after."""
    made = []

    def make(model: str, *, connect: bool = True, driver_kw: dict | None = None, **knobs):
        drv = driver_class(model)(sim_url(model, **knobs), **(driver_kw or {}))
        made.append(drv)
        if connect:
            drv.connect()
        return drv

    yield make
    for drv in made:
        try:
            drv.transport.close()
        finally:
            safety.unregister(drv)


def port_of(drv):
    """The simulated port under a driver."""
    return drv.transport.port

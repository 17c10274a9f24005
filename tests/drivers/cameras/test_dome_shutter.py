"""The dome's own shutter as a trigger (DEVICES.md §3b), and the device listing."""

from __future__ import annotations

import pytest

import simulators  # noqa: F401
from drivers.cameras.dome_shutter import DomeShutter
from drivers.cameras.listing import list_devices
from drivers.domes import driver_class
from drivers.errors import Unsupported


@pytest.mark.parametrize("model", ["nab", "rtiacq"])
def test_dome_shutter_fires(model):
    with driver_class(model)(f"rtisim://{model}?time_scale=0") as dome:
        DomeShutter(dome).fire(pulse_s=0.05)
        shots = [e for e in dome.transport.port.sim.events if e[1] == "shutter"]
    assert len(shots) == 1


@pytest.mark.parametrize("model", ["elexol", "gwu", "rtipy", "minirti"])
def test_no_shutter_output(model):
    drv = driver_class(model)(f"rtisim://{model}?time_scale=0")
    with pytest.raises(Unsupported, match="no host-fired shutter"):
        DomeShutter(drv)


def test_listing_shape():
    found = list_devices()
    assert set(found) == {"serial_ports", "usb_cameras", "usb_note", "simulated"}
    assert "rtisim://minirti" in found["simulated"]

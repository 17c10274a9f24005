"""The one suite every dome driver passes against its own simulator (DEVICES.md §1, §2)."""

from __future__ import annotations

import pytest

from drivers import safety
from drivers.domes import DRIVERS
from drivers.errors import Unsupported
from rtiacq.core.errors import InputError

MODELS = tuple(DRIVERS)


def port_of(drv):
    return drv.transport.port

EXPECTED = {  # model → (LED count, bands, identity confidence)
    "rtiacq": (192, ("WHITE", "UV365", "IR940"), "certain"),
    "elexol": (76, ("WHITE",), "certain"),
    "gwu": (192, ("UV365", "WHITE", "IR945"), "certain"),
    "nab": (65, ("WHITE", "UV365"), "certain"),
    "rtipy": (72, ("WHITE",), "likely"),
    "minirti": (64, ("WHITE",), "assumed"),
}


@pytest.mark.parametrize("model", MODELS)
def test_connect_identifies_and_leaves_all_off(open_driver, model):
    drv = open_driver(model)
    count, bands, confidence = EXPECTED[model]
    assert drv.identity.model == model
    assert drv.led_count == count
    assert drv.bands == bands
    assert drv.identity.confidence == confidence
    assert drv.identity.evidence
    assert port_of(drv).lit == frozenset()  # Nab lit all white at boot: switched off


@pytest.mark.parametrize("model", MODELS)
def test_every_led_lights_alone(open_driver, model):
    drv = open_driver(model)
    port = port_of(drv)
    for i in range(drv.led_count):
        drv.led_on(i, on_time_s=1.0)
        assert port.lit == {i}, f"{model} LED {i}"
    drv.all_off()
    assert port.lit == frozenset()


@pytest.mark.parametrize("model", MODELS)
def test_out_of_order_leds_and_level_zero(open_driver, model):
    drv = open_driver(model)
    port = port_of(drv)
    for i in (drv.led_count - 1, 3, 0, 3):
        drv.led_on(i, on_time_s=1.0)
        assert port.lit == {i}
    drv.led_on(2, level=0)
    assert port.lit == frozenset()


@pytest.mark.parametrize("model", MODELS)
def test_out_of_range_is_a_user_error(open_driver, model):
    drv = open_driver(model)
    with pytest.raises(InputError, match="out of range"):
        drv.led_on(drv.led_count, on_time_s=1.0)
    with pytest.raises(InputError):
        drv.led_on(-1, on_time_s=1.0)
    assert port_of(drv).lit == frozenset()


@pytest.mark.parametrize("model", MODELS)
def test_close_and_exceptions_leave_all_off(open_driver, model):
    drv = open_driver(model, connect=False)
    with pytest.raises(RuntimeError), drv:
        drv.led_on(1, on_time_s=5.0)
        assert port_of(drv).lit == {1}
        raise RuntimeError("user code failed")
    assert port_of(drv).lit == frozenset()
    assert drv not in safety.live_drivers()


@pytest.mark.parametrize("model", MODELS)
def test_exit_handler_switches_off(open_driver, model):
    drv = open_driver(model)
    drv.led_on(4, on_time_s=10.0)
    assert drv in safety.live_drivers()
    safety.all_off_everywhere()  # what atexit and the signal handlers call
    assert port_of(drv).lit == frozenset()


@pytest.mark.parametrize("model", MODELS)
def test_shutter_where_the_dome_has_one(open_driver, model):
    drv = open_driver(model)
    sim = port_of(drv).sim
    if not drv.HAS_SHUTTER:
        with pytest.raises(Unsupported):
            drv.shutter(100)
        return
    with pytest.raises(InputError, match="out of range"):
        drv.shutter(0)
    t0 = drv.clock.now()
    drv.shutter(50 if model == "nab" else 120)
    shots = [e for e in sim.events if e[1] == "shutter"]
    assert len(shots) == 1 and shots[0][0] >= t0
    assert drv.clock.now() - t0 >= 0.05  # the reply comes when the pulse has ended


@pytest.mark.parametrize("model", MODELS)
def test_keep_alive_and_reconnect_reidentify(open_driver, model):
    drv = open_driver(model)
    drv.led_on(2, on_time_s=1.0)
    drv.keep_alive()
    drv._reconnect()  # what the driver does after losing the port
    assert drv.identity.model == model
    assert port_of(drv).lit == frozenset()
    drv.led_on(6, on_time_s=1.0)
    assert port_of(drv).lit == {6}


@pytest.mark.parametrize("model", MODELS)
def test_builtin_geometry_matches_the_driver(open_driver, model):
    drv = open_driver(model, connect=False)
    dome = drv.dome
    assert dome.nominal is True and dome.model == model
    assert [led.index for led in dome.leds] == list(range(drv.led_count))
    assert tuple(dome.bands()) == EXPECTED[model][1]


@pytest.mark.filterwarnings("ignore::rtiacq.core.errors.RtiacqWarning")  # the .lp's own quirks
def test_geometry_from_the_rtiacquire_lp(open_driver, shared_data):
    lp = shared_data / "domes" / "rtiacquire" / "rtiacquire.lp"
    drv = open_driver("elexol", connect=False, driver_kw={"dome": lp})
    assert len(drv.dome.leds) == drv.led_count == 76

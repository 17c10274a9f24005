"""Fault injection on every driver (DEVICES.md §2a knobs): recover, or a typed error that
names the device, the port and what happened — and no LED left on afterwards."""

from __future__ import annotations

import pytest

from drivers.domes import DRIVERS
from drivers.errors import DeviceLost, LedFault
from rtiacq.core.errors import DeviceError

MODELS = tuple(DRIVERS)


def lit(drv):
    return drv.transport.port.lit


def sim(drv):
    return drv.transport.port.sim


def assert_names_device(exc: DeviceError, model: str) -> None:
    assert exc.device == model
    assert exc.port.startswith(f"rtisim://{model}")
    assert model in str(exc) and "rtisim://" in str(exc)
    assert "\n" not in str(exc)


def exercise(drv, leds=(0, 3, 7)) -> None:
    for i in leds:
        drv.led_on(i, on_time_s=1.0)
        assert lit(drv) == {i}
    drv.all_off()
    assert lit(drv) == frozenset()


@pytest.mark.parametrize("model", MODELS)
def test_boot_loss(open_driver, model):
    drv = open_driver(model, boot_loss=5)
    exercise(drv)


@pytest.mark.parametrize("model", MODELS)
def test_latency_spikes(open_driver, model):
    drv = open_driver(model, latency_ms=5, latency_spike_ms=900, spike_every=4)
    exercise(drv, leds=(0, 1, 2, 3, 4, 5))


# about three typical replies apart, so that a retry can get through
GARBLE_EVERY = {"rtiacq": 97, "elexol": 53, "gwu": 211, "nab": 331, "rtipy": 149, "minirti": 5}
DROP_EVERY = {"rtiacq": 173, "elexol": 61, "gwu": 233, "nab": 401, "rtipy": 173, "minirti": 23}


def exercise_until_faults(drv, kind: str, n_faults: int = 3) -> int:
    """Light LEDs one after another until the simulator has injected ``n_faults``."""
    s = sim(drv)
    t0 = drv.clock.now()
    for k in range(200):
        i = (k * 7) % drv.led_count
        drv.led_on(i, on_time_s=1.0)
        assert lit(drv) == {i}, f"LED {i}"
        faults = [e for e in s.events if e[1] == kind and e[0] >= t0]
        if len(faults) >= n_faults:
            break
    drv.all_off()
    assert lit(drv) == frozenset()
    return len(faults)


@pytest.mark.parametrize("model", MODELS)
def test_garbled_replies(open_driver, model):
    drv = open_driver(model)
    s = sim(drv)
    s.fault_directions = frozenset({"to_host"})  # the replies, not the commands
    s.set_knobs(garble_every=GARBLE_EVERY[model], seed=3)
    assert exercise_until_faults(drv, "garble") >= 3


@pytest.mark.parametrize("model", MODELS)
def test_dropped_bytes_recovered(open_driver, model):
    drv = open_driver(model)
    sim(drv).set_knobs(drop_every=DROP_EVERY[model])
    assert exercise_until_faults(drv, "drop") >= 3


@pytest.mark.parametrize("model", MODELS)
def test_timeout_is_typed_and_leaves_all_off(open_driver, model):
    drv = open_driver(model)
    drv.led_on(3, on_time_s=1.0)
    sim(drv).set_knobs(latency_ms=8000)  # every reply now comes far too late
    with pytest.raises(DeviceError) as info:
        drv.led_on(5, on_time_s=1.0)
        drv.led_on(6, on_time_s=1.0)
    assert_names_device(info.value, model)
    drv.clock.sleep(60.0)  # whatever was queued has run by now
    assert lit(drv) == frozenset()


@pytest.mark.parametrize("model", MODELS)
def test_unplug_and_replug_reconnects(open_driver, model):
    drv = open_driver(model)
    drv.led_on(2, on_time_s=1.0)
    s = sim(drv)
    resets = s.resets
    s.unplug_after(1, back_after_ms=700)
    drv.led_on(4, on_time_s=1.0)  # the port vanishes; driver reopens, re-identifies, retries
    assert s.resets == resets + 1
    assert drv.identity.model == model
    assert lit(drv) == {4}
    drv.all_off()
    assert lit(drv) == frozenset()


@pytest.mark.parametrize("model", MODELS)
def test_unplugged_for_good(open_driver, model):
    drv = open_driver(model)
    drv.led_on(2, on_time_s=1.0)
    s = sim(drv)
    s.unplug_after(1)
    with pytest.raises(DeviceLost) as info:
        drv.led_on(4, on_time_s=1.0)
    assert_names_device(info.value, model)
    assert "not back" in str(info.value) or "lost" in str(info.value)
    assert lit(drv) == frozenset()  # an unplugged controller has no power


def test_watchdog_trip_reference_protocol(open_driver):
    drv = open_driver("rtiacq", watchdog_ms=1000)
    assert drv.wdt_s == 1.0
    drv.led_on(9)
    drv.clock.sleep(0.6)
    drv.keep_alive()  # in time: stays lit
    drv.clock.sleep(0.6)
    assert lit(drv) == {9}
    drv.clock.sleep(2.0)
    assert lit(drv) == frozenset()  # the controller switched off by itself
    with pytest.raises(DeviceError, match="watchdog tripped") as info:
        drv.keep_alive()
    assert_names_device(info.value, "rtiacq")
    drv.led_on(9)  # and the driver goes on afterwards
    assert lit(drv) == {9}


@pytest.mark.parametrize("model", [m for m in MODELS if m != "rtiacq"])
def test_watchdog_on_other_models(open_driver, model):
    """A §1 firmware has no watchdog; with the deliberate ``watchdog_ms`` deviation the
    LEDs go off by themselves and the driver carries on."""
    drv = open_driver(model, watchdog_ms=1500)
    drv.led_on(1, on_time_s=1.0)
    drv.clock.sleep(3.0)
    assert lit(drv) == frozenset()
    exercise(drv, leds=(2,))


def test_dead_led_reference_protocol(open_driver):
    drv = open_driver("rtiacq", dead_led=[5, 70])
    with pytest.raises(LedFault) as info:
        drv.led_on(70)
    assert info.value.led == 70
    assert_names_device(info.value, "rtiacq")
    assert "LED 70" in str(info.value) and "ERR 9" in str(info.value)
    assert lit(drv) == frozenset()
    drv.led_on(6)
    assert lit(drv) == {6}


@pytest.mark.parametrize("model", [m for m in MODELS if m != "rtiacq"])
def test_dead_led_cannot_be_known(open_driver, model):
    """§2 rule 7: the §1 devices answer as usual; the LED stays dark (the frame check finds
    it); the driver neither fails nor pretends."""
    drv = open_driver(model, dead_led=[5])
    drv.led_on(5, on_time_s=1.0)
    assert lit(drv) == frozenset()
    assert sim(drv).commanded == {5}
    drv.led_on(6, on_time_s=1.0)
    assert lit(drv) == {6}

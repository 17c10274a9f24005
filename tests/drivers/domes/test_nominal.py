"""The nominal dome.json files shipped in rtiacq/core/domes match their generator and the
documented LED counts and numbering (DEVICES.md §1)."""

from __future__ import annotations

import numpy as np
import pytest

from drivers.domes.nominal import nominal_domes
from rtiacq.core.dome import builtin_dome
from rtiacq.core.geometry import angles_from_direction

COUNTS = {"rtiacq": 192, "elexol": 76, "gwu": 192, "nab": 65, "rtipy": 72, "minirti": 64}


@pytest.mark.parametrize("model", sorted(COUNTS))
def test_shipped_file_matches_generator(model):
    shipped = builtin_dome(model)
    made = nominal_domes()[model]
    assert shipped.nominal and len(shipped.leds) == COUNTS[model]
    assert [(led.index, led.band) for led in shipped.leds] == \
        [(led.index, led.band) for led in made.leds]
    np.testing.assert_allclose(shipped.positions_mm(), made.positions_mm(), atol=1e-3)
    _, el = angles_from_direction(shipped.directions())
    assert np.all(el > 0)  # every LED above the base plane


def test_gwu_rings_follow_the_firmware_numbering():
    dome = builtin_dome("gwu")
    _, el = angles_from_direction(dome.directions())
    # LED id 1–8 (objects 0–7) are ring 0 (ledObj.cpp); id 9 starts ring 1
    assert np.allclose(el[0:8], el[0]) and el[8] > el[7]
    assert dome.leds[64].band == "WHITE" and dome.leds[128].band == "IR945"

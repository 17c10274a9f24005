"""Unit checks of calibration.horizon: a circle that is a mirror sphere's reflected horizon,
not its rim, puts the low lights below the horizon."""

from __future__ import annotations

import numpy as np
import pytest

from calibration.horizon import horizon_fractions


class _Scan:
    """The two things of a StackScan that the horizon test reads."""

    scale = 1
    size_px = (512, 512)

    @staticmethod
    def to_full(uv):
        return np.asarray(uv, np.float64)


def _ring_trail(radius_px: float, elevations_deg, centre=(256.0, 256.0)) -> np.ndarray:
    """The highlight spots (u, v, frame) of a mirror sphere of ``radius_px`` under lights
    at those elevations, eight azimuths each, orthographic camera."""
    rows, k = [], 0
    for e in elevations_deg:
        rho = radius_px * np.sin(np.radians(90.0 - e) / 2.0)
        for a in np.radians(np.arange(0, 360, 45) + 10 * e):
            rows.append((centre[0] + rho * np.cos(a), centre[1] + rho * np.sin(a), k))
            k += 1
    return np.array(rows, np.float64)


def test_the_mirrored_horizon_puts_the_low_lights_below_it():
    trail = _ring_trail(60.0, [10, 20, 35, 50, 70, 90])
    c = np.array([256.0, 256.0])
    assert horizon_fractions(_Scan(), trail, c, 60.0, None) == (0.0, 0.0)
    # the horizon circle r/√2: the 10° and 20° rings (16 of 48 frames) fall below it
    # (at −41° and −18°; the 35° ring comes out at +8°)
    low, _outside = horizon_fractions(_Scan(), trail, c, 60.0 / np.sqrt(2.0), None)
    assert low == pytest.approx(16 / 48)

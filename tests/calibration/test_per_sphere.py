"""The highlight search disc under orthographic and pinhole cameras."""

from __future__ import annotations

import numpy as np
import pytest

from calibration.per_sphere import search_tilt_deg
from calibration.spheres import Sphere


def _sphere(u: float, v: float) -> Sphere:
    return Sphere(1, (u, v), 40.0, "black", 0.1, 0.01, 0.01, "auto", 360)


def test_orthographic_keeps_the_tilt():
    assert search_tilt_deg(_sphere(10.0, 10.0), 50.0, None, (384, 384)) == 50.0


@pytest.mark.parametrize("off_px", [0.0, 100.0, 300.0])
def test_pinhole_adds_half_the_off_axis_angle(off_px):
    f_px = 500.0
    s = _sphere(191.5 + off_px, 191.5)
    want = 50.0 + np.degrees(np.arctan(off_px / f_px)) / 2
    assert search_tilt_deg(s, 50.0, f_px, (384, 384)) == pytest.approx(want, abs=1e-9)

"""Near-light factors, vignetting, normalisation and dark frames (calibration.intensity)."""

from __future__ import annotations

import numpy as np
import pytest

from calibration.intensity import (
    emission_factors,
    grid_points_mm,
    inverse_square_factors,
    normalise_intensity,
    subtract_dark,
    vignetting_cos4,
)
from simulators.scene import SceneConfig
from simulators.scene.camera import vignetting_at
from simulators.scene.lights import light_at, make_leds


def test_near_factors_match_the_simulator_irradiance_model():
    cfg = SceneConfig(size_px=(200, 150), near_radius=3, led_spread_pct=0, lights=25)
    leds = make_leds(cfg)
    gu, gv = np.linspace(0, 199, 9), np.linspace(0, 149, 7)
    pts = grid_points_mm(gu, gv, cfg.size_px, mm_per_px=cfg.mm_per_px)
    assert pts.shape == (7, 9, 3)
    k = inverse_square_factors(leds.positions_mm, pts, leds.radius_mm) * emission_factors(
        leds.positions_mm, pts)
    for i in (0, 7, 24):
        _l, truth = light_at(leds, i, pts)
        np.testing.assert_allclose(k[i], truth, rtol=1e-10)


def test_vignetting_is_cos4_and_one_at_centre():
    size = (301, 201)
    u, v = np.meshgrid(np.arange(0, 301, 25), np.arange(0, 201, 25))
    np.testing.assert_allclose(vignetting_cos4(u, v, size, focal_px=420.0),
                               vignetting_at(u, v, size_px=size, focal_px=420.0), rtol=1e-12)
    assert vignetting_cos4(150, 100, size, focal_px=420.0) == pytest.approx(1.0)
    assert np.all(vignetting_cos4(u, v, size, focal_px=None) == 1.0)


def test_normalise_median_one_at_centre():
    rng = np.random.default_rng(0)
    k = rng.uniform(0.5, 2.0, (5, 17, 17))
    gu = gv = np.linspace(0, 511, 17)
    out = normalise_intensity(k, gu, gv, (512, 512))
    assert out.dtype == np.float32
    assert np.median(out[:, 8, 8]) == pytest.approx(1.0, abs=1e-6)
    # an even grid: the centre falls between nodes and is interpolated
    gu2 = np.linspace(0, 511, 16)
    out2 = normalise_intensity(k[:, :16, :16], gu2, gu2, (512, 512))
    centre = out2[:, 7:9, 7:9].mean(axis=(1, 2))
    assert np.median(centre) == pytest.approx(1.0, abs=1e-6)


def test_subtract_dark():
    f = np.full((4, 5, 3), 0.5, np.float32)
    d = np.full((4, 5, 3), 0.1, np.float32)
    np.testing.assert_allclose(subtract_dark(f, d), 0.4, atol=1e-7)
    np.testing.assert_allclose(subtract_dark(f, d, exposure_ratio=2.0), 0.3, atol=1e-7)
    assert subtract_dark(d, f).min() == 0.0
    assert subtract_dark(d, f, clamp=False).min() < 0
    with pytest.raises(ValueError, match="shape"):
        subtract_dark(f, d[:, :4])

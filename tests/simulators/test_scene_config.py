"""SceneConfig defaults are CLI.md's; bad values are one-line InputErrors."""

from __future__ import annotations

import pytest

from rtiacq.core.errors import InputError
from simulators.scene import SceneConfig, validate


def test_defaults_are_cli_md():
    c = SceneConfig()
    assert c.size_px == (1024, 1024) and c.lights == "49" and c.spheres == 2
    assert c.sphere_diameter_px == 150 and c.sphere_kind == "black" and c.material == "stone"
    assert c.near_radius is None and c.noise and not c.vignetting and c.drift_px == 0
    assert c.white == "none" and c.format == "jpg" and c.focal_mm is None
    assert c.sensor_mm == 36 and c.led_mm == 5 and c.led_spread_pct == 0 and c.psf_px == 0.7
    assert c.ambient == 0 and c.mm_per_px == 0.1 and c.relief_mm == 2 and c.seed == 0
    assert c.shadows and c.jpeg_quality >= 95
    validate(c)


@pytest.mark.parametrize("field, value", [
    ("spheres", 5), ("spheres", -1), ("sphere_kind", "glass"), ("material", "cheese"),
    ("near_radius", 0.1), ("near_radius", "far"), ("white", "dots"), ("format", "gif"), ("focal_mm", 1.0),
    ("led_mm", 0.0), ("led_spread_pct", 150), ("psf_px", -1), ("ambient", 2), ("lights", 0),
    ("lights", "no/such/dome.json"), ("size_px", (8, 8)), ("drift_px", 500),
    ("jpeg_quality", 80), ("sphere_diameter_px", 600),
])
def test_bad_values_raise_one_line_input_error(field, value):
    with pytest.raises(InputError) as exc:
        validate(SceneConfig(**{field: value}))
    assert "\n" not in str(exc.value)

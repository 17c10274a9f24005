"""Light sets: the SynthRTI ring, N even lights, geometry files, per-LED spread, near lights."""

from __future__ import annotations

import numpy as np
import pytest

from rtiacq.core.dome import from_directions, write_dome_json
from rtiacq.core.lp import read_lp, write_lp
from simulators.scene import SceneConfig, build_scene, render_frame, simulate


def test_default_is_the_synthrti_ring():
    leds = build_scene(SceneConfig(size_px=(64, 64), spheres=0)).leds
    elev = np.degrees(np.arcsin(leds.directions[:, 2]))
    counts = [int(np.sum(np.isclose(elev, e, atol=1e-9))) for e in (10, 30, 50, 70, 90)]
    assert counts == [18, 12, 10, 8, 1]
    assert leds.kind == "directional" and leds.radius_mm == 300.0
    np.testing.assert_allclose(leds.positions_mm, 300.0 * leds.directions)


def test_even_lights_and_near_radius():
    sc = build_scene(SceneConfig(size_px=(80, 60), spheres=0, lights=30, near_radius=3.0))
    assert sc.leds.n == 30 and sc.leds.kind == "near"
    np.testing.assert_allclose(np.linalg.norm(sc.leds.positions_mm, axis=1), 3 * 80 * 0.1)
    np.testing.assert_allclose(np.linalg.norm(sc.leds.directions, axis=1), 1, atol=1e-12)


@pytest.mark.parametrize("kind", ["dome.json", "lp"])
def test_geometry_file(tmp_path, kind):
    dirs = np.array([[0.3, 0.1, 0.95], [-0.5, 0.2, 0.84], [0.0, -0.6, 0.8]])
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    if kind == "lp":
        path = tmp_path / "d.lp"
        write_lp(path, ["a1.jpg", "a2.jpg", "a3.jpg"], dirs)
    else:
        path = tmp_path / "dome.json"
        write_dome_json(path, from_directions(dirs, model="test", radius_mm=250.0))
    doc = simulate(SceneConfig(size_px=(64, 64), spheres=1, sphere_diameter_px=16,
                               lights=str(path), noise=False), tmp_path / "out")
    got = np.array([d["direction"] for d in doc["lights"]["leds"]])
    np.testing.assert_allclose(got, dirs, atol=1e-6)  # .lp holds 6 decimals
    np.testing.assert_allclose(read_lp(tmp_path / "out" / "lights.lp").directions, dirs,
                               atol=1e-6)


def test_led_spread_changes_gain_and_colour_within_bounds():
    base = dict(size_px=(64, 64), spheres=0, lights=40, noise=False, material="plaster",
                shadows=False)
    flat = build_scene(SceneConfig(**base))
    spread = build_scene(SceneConfig(led_spread_pct=10.0, **base))
    g = spread.leds.gains
    assert np.all(np.abs(g - 1) <= 0.1) and g.std() > 0.02
    np.testing.assert_allclose(spread.leds.rgb.mean(axis=1), 1.0)
    assert np.all(np.abs(spread.leds.rgb - 1) <= 0.1) and spread.leds.rgb.std() > 0.005
    for i in (0, 17, 39):
        ratio = render_frame(spread, i)[5, 5] / render_frame(flat, i)[5, 5]
        np.testing.assert_allclose(ratio, g[i] * spread.leds.rgb[i], rtol=1e-5)


def test_psf_scene_blurs_the_relief():
    base = dict(size_px=(96, 96), spheres=0, lights=3, noise=False)
    a = render_frame(build_scene(SceneConfig(**base)), 0)
    b = render_frame(build_scene(SceneConfig(psf_scene=True, **base)), 0)
    import cv2
    np.testing.assert_allclose(b, cv2.GaussianBlur(a, (0, 0), 0.7,
                                                   borderType=cv2.BORDER_REFLECT), atol=1e-6)
    assert np.abs(a - b).max() > 1e-3


def test_near_lights_at_the_dome_files_own_positions(tmp_path):
    dirs = np.array([[0.3, 0.1, 0.95], [-0.5, 0.2, 0.84], [0.0, -0.6, 0.8]])
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    path = tmp_path / "dome.json"
    write_dome_json(path, from_directions(dirs, model="test", radius_mm=250.0))
    sc = build_scene(SceneConfig(size_px=(64, 64), spheres=0, lights=str(path),
                                 near_radius="dome"))
    assert sc.leds.kind == "near" and sc.leds.radius_mm == 250.0
    np.testing.assert_allclose(sc.leds.positions_mm, 250.0 * dirs, atol=1e-9)
    from rtiacq.core.errors import InputError
    with pytest.raises(InputError):
        build_scene(SceneConfig(size_px=(64, 64), spheres=0, lights=12, near_radius="dome"))

"""Sphere highlights sit at the analytic mirror point; truth directions match the LEDs."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rtiacq.bench.render import highlight_centroid
from simulators.scene import SceneConfig, build_scene, render_frame
from simulators.scene.truth import frame_names, truth_doc


def _check_highlights(cfg: SceneConfig, frames, tol_px: float) -> float:
    scene = build_scene(cfg)
    doc = truth_doc(scene, frame_names(scene.n_frames, ".jpg"))
    worst = 0.0
    for i in frames:
        img = render_frame(scene, i)
        for s in doc["spheres"]:
            want = s["highlights_px"][i]
            got = highlight_centroid(img, want)
            err = float(np.hypot(got[0] - want[0], got[1] - want[1]))
            worst = max(worst, err)
            assert err <= tol_px, f"frame {i}: centroid {got} vs mirror point {want}: {err:.3f} px"
    return worst


def test_highlight_centroids_all_49_ring_lights_directional():
    # Every ring light is at 10° elevation or above. At grazing incidence (elevation → 0°)
    # the mirror point tends to 45° on the sphere (0.71 r from its centre), still far from
    # the rim, so the LED's reflected disc stays compact; only lights below the horizon
    # (z ≤ 0) have no highlight (null in the truth).
    cfg = SceneConfig(size_px=(320, 320), spheres=4, sphere_diameter_px=100, noise=False,
                      shadows=False)
    worst = _check_highlights(cfg, range(49), 0.05)
    assert worst < 0.05


@pytest.mark.parametrize("near, led_mm", [(3.0, 5.0), (1.5, 5.0), (3.0, 10.0)])
def test_highlight_centroids_near_lights(near, led_mm):
    # The centroid of the LED disc's reflection departs from the mirror point of its centre
    # by a term of second order in the disc's angular size: about 0.01 px for 5 mm at
    # 300 mm, 0.025 px at 1.5 field widths, but ~0.09 px for a dome of 1 field width or a
    # 10 mm LED at 1.5 — there the centroid no longer meets 0.05 px (highlights_px stays the
    # analytic mirror point of the LED centre).
    cfg = SceneConfig(size_px=(400, 400), spheres=2, sphere_diameter_px=120, noise=False,
                      shadows=False, near_radius=near, led_mm=led_mm)
    _check_highlights(cfg, range(0, 49, 8), 0.05)


def test_highlight_centroids_chrome_and_drift():
    cfg = SceneConfig(size_px=(320, 320), spheres=2, sphere_diameter_px=100, noise=False,
                      sphere_kind="chrome", drift_px=6.0, lights=12)
    _check_highlights(cfg, range(12), 0.05)


@pytest.mark.parametrize("near", [None, 2.0])
def test_sphere_directions_agree_with_led_positions(near):
    cfg = SceneConfig(size_px=(300, 260), spheres=4, sphere_diameter_px=60, lights="49",
                      near_radius=near, noise=False)
    scene = build_scene(cfg)
    doc = truth_doc(scene, frame_names(scene.n_frames, ".jpg"))
    w, h = doc["size_px"]
    mm = doc["mm_per_px"]
    for s in doc["spheres"]:
        cu, cv = s["center_px"]
        r = s["radius_px"]
        c = np.array([(cu - (w - 1) / 2) * mm, -(cv - (h - 1) / 2) * mm, r * mm])
        for i, led in enumerate(doc["lights"]["leds"]):
            du, dv = doc["drift_px"][i]
            u, v = s["highlights_px"][i]
            nx, ny = (u - du - cu) / r, -(v - dv - cv) / r
            n = np.array([nx, ny, np.sqrt(1 - nx * nx - ny * ny)])
            p = c + r * mm * n
            d = np.asarray(s["directions"][i])
            if near is None:
                want = np.asarray(led["direction"])
            else:
                want = np.asarray(led["position_mm"]) - p
                want /= np.linalg.norm(want)
            np.testing.assert_allclose(d, want, atol=1e-6)
            # mirror law at that point: the normal bisects the light and the view
            hv = (d + [0, 0, 1]) / np.linalg.norm(d + [0, 0, 1])
            np.testing.assert_allclose(hv, n, atol=1e-6)
    if near is not None:
        d0 = np.asarray(doc["spheres"][0]["directions"][0])
        d1 = np.asarray(doc["spheres"][1]["directions"][0])
        assert np.degrees(np.arccos(np.clip(d0 @ d1, -1, 1))) > 1.0  # near: they differ


def test_sphere_layout_corners_in_order():
    cfg = SceneConfig(size_px=(400, 300), spheres=4, sphere_diameter_px=60, lights=3)
    doc = truth_doc(build_scene(cfg), frame_names(3, ".jpg"))
    centres = [s["center_px"] for s in doc["spheres"]]
    assert centres == [[45.0, 45.0], [354.0, 254.0], [354.0, 45.0], [45.0, 254.0]]
    assert all(s["radius_px"] == 30.0 for s in doc["spheres"])


@pytest.mark.slow
def test_highlight_centroids_default_scene_full_size():
    """The default scene (1024 px, 150 px spheres, 49 ring lights), all four spheres."""
    cfg = SceneConfig(spheres=4, noise=False)
    worst = _check_highlights(cfg, range(49), 0.05)
    assert worst < 0.05


@settings(max_examples=60, deadline=None)
@given(cu=st.floats(40, 200), cv=st.floats(40, 200), r=st.floats(8, 40),
       az=st.floats(0, 360), el=st.floats(5, 90), radius=st.one_of(st.none(), st.floats(100, 2000)))
def test_mirror_point_obeys_the_mirror_law(cu, cv, r, az, el, radius):
    from simulators.scene.lights import Leds
    from simulators.scene.spheres import make_sphere, mirror_point

    a, e = np.radians(az), np.radians(el)
    d = np.array([[np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)]])
    near = radius is not None
    leds = Leds("near" if near else "directional", radius or 300.0, 5.0, d,
                d * (radius or 300.0), np.ones(1), np.ones((1, 3)), ("white",))
    s = make_sphere((cu, cv), r, "black", size_px=(240, 240), mm_per_px=0.1, supersample=1,
                    margin_px=0)
    (u, v), ldir, h = mirror_point(s, leds, 0, mm_per_px=0.1)
    assert np.linalg.norm(h) == pytest.approx(1, abs=1e-12)
    np.testing.assert_allclose(h, (ldir + [0, 0, 1]) / np.linalg.norm(ldir + [0, 0, 1]),
                               atol=1e-9)
    p = s.center_mm + r * 0.1 * h
    if near:
        want = leds.positions_mm[0] - p
        np.testing.assert_allclose(ldir, want / np.linalg.norm(want), atol=1e-9)
    else:
        np.testing.assert_allclose(ldir, d[0], atol=1e-12)
    assert np.hypot(u - cu, v - cv) <= r * np.sqrt(0.5) + 1e-9  # h within 45° of the view


def test_sphere_reflections_mirror_the_plane_with_schlick_fresnel():
    """Over a uniform plane of radiance L, a sphere pixel reflects F(n_z)·L where its
    reflected view ray points down (n_z < 1/√2), nothing where it sees the dark dome."""
    from simulators.scene.spheres import _schlick, reflect_plane

    cfg = SceneConfig(size_px=(320, 320), spheres=1, sphere_diameter_px=100, noise=False,
                      sphere_reflections=True)
    scene = build_scene(cfg)
    s = scene.spheres[0]
    plane = np.full((320, 320, 3), 0.3, np.float32)
    got = reflect_plane(s, plane, size_px=scene.size_px, mm_per_px=cfg.mm_per_px)
    n = s.normals.astype(np.float64)
    nz = n[..., 2] / np.maximum(np.linalg.norm(n, axis=-1), 1e-12)
    full = s.coverage >= 0.999
    down = full & (nz < np.sqrt(0.5) - 1e-3)
    up = full & (nz > np.sqrt(0.5) + 1e-3)
    want = _schlick(s.material.f0_rgb, nz[down]) * 0.3
    assert np.allclose(got[down], want, rtol=1e-4, atol=1e-7)
    assert np.all(got[up] == 0)
    # near the rim the sphere mirrors almost all of the plane (Fresnel → 1)
    rim = full & (nz < 0.15)
    assert rim.any() and got[rim].min() >= 0.3 * 0.45


def test_sphere_reflections_off_leave_the_frame_unchanged():
    """The switch only adds the mirrored plane: off (the default), frames are as before."""
    cfg = SceneConfig(size_px=(192, 192), spheres=1, sphere_diameter_px=60, noise=False)
    assert cfg.sphere_reflections is False
    off = render_frame(build_scene(cfg), 3)
    from dataclasses import replace

    on = render_frame(build_scene(replace(cfg, sphere_reflections=True)), 3)
    diff = np.abs(on - off).max(axis=2)
    assert diff.max() > 1e-3          # the rim shows the plane
    scene = build_scene(cfg)
    s = scene.spheres[0]
    u0, v0, u1, v1 = s.box
    outside = np.ones(diff.shape, bool)
    outside[v0:v1, u0:u1] = False
    assert diff[outside].max() == 0   # nothing changes away from the sphere


def test_sphere_reflections_under_a_pinhole_follow_the_view_ray():
    """With a pinhole camera the Fresnel weight and the reflected ray use each pixel's own
    view vector: the sphere mirrors almost all of the plane along its silhouette (n·v → 0),
    on the side toward the image centre as on the far side, where n_z alone would not say."""
    from simulators.scene.spheres import _schlick, reflect_plane

    cfg = SceneConfig(size_px=(320, 320), spheres=1, sphere_diameter_px=100, noise=False,
                      sphere_reflections=True, focal_mm=35.0)
    scene = build_scene(cfg)
    s = scene.spheres[0]
    eye = scene.pinhole.origin
    plane = np.full((320, 320, 3), 0.3, np.float32)
    got = reflect_plane(s, plane, size_px=scene.size_px, mm_per_px=cfg.mm_per_px, eye_mm=eye)
    n = s.normals.astype(np.float64)
    n /= np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)
    v = eye - s.points_mm.astype(np.float64)
    v /= np.linalg.norm(v, axis=-1, keepdims=True)
    ndv = np.sum(n * v, axis=-1)
    r_z = 2 * ndv * n[..., 2] - v[..., 2]
    full = s.coverage >= 0.999
    down = full & (r_z < -1e-3)
    want = _schlick(s.material.f0_rgb, ndv[down]) * 0.3
    assert np.allclose(got[down], want, rtol=1e-4, atol=1e-7)
    assert np.all(got[full & (r_z > 1e-3)] == 0)
    rim = full & (ndv < 0.15)
    assert rim.any() and got[rim].min() >= 0.3 * 0.45
    # the orthographic formula differs here: the camera is close and the sphere off axis
    ortho = reflect_plane(s, plane, size_px=scene.size_px, mm_per_px=cfg.mm_per_px)
    assert np.abs(ortho[rim] - got[rim]).max() > 0.05
